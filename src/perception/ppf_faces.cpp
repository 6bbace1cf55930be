// The PPF localizer's planar-face candidates: a view that shows one flat face of a box (whole,
// or partly hidden) gives point pairs nothing to go on, so the model's faces are laid onto the
// scene's planar patches.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "poseservo/perception/ppf_localizer.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

namespace ppf_detail {

double outlineTurn(const std::vector<Eigen::Vector2d>& polygon, std::size_t i) {
  const std::size_t n = polygon.size();
  const Eigen::Vector2d a = polygon[i] - polygon[(i + n - 1) % n], b = polygon[(i + 1) % n] - polygon[i];
  return std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
}

bool rectangularOutline(const std::vector<Eigen::Vector2d>& outline) {
  int sharp = 0;
  for (std::size_t i = 0; i < outline.size(); ++i) sharp += outlineTurn(outline, i) > 1.05;
  return sharp >= 3 && outline.size() <= 8;
}

bool rectangleHolds(const Eigen::Vector2d& centre, const Eigen::Vector2d& u, double half_u, double half_v,
                    const std::vector<Eigen::Vector2d>& polygon, double tolerance) {
  const Eigen::Vector2d v(-u.y(), u.x());
  return std::all_of(polygon.begin(), polygon.end(), [&](const Eigen::Vector2d& q) {
    return std::abs((q - centre).dot(u)) <= half_u + tolerance &&
           std::abs((q - centre).dot(v)) <= half_v + tolerance;
  });
}

std::vector<Eigen::Vector2d> simplifiedHull(std::vector<Eigen::Vector2d> points, double min_turn) {
  if (points.size() < 3) return points;
  std::sort(points.begin(), points.end(),
            [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  const auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  std::vector<Eigen::Vector2d> hull(2 * points.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {  // lower chain
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  for (std::size_t i = points.size() - 1, lower = k + 1; i-- > 0;) {  // upper chain
    while (k >= lower && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  hull.resize(k > 1 ? k - 1 : k);
  const auto turn = [&](std::size_t i) { return outlineTurn(hull, i); };
  while (hull.size() > 3) {
    std::size_t shallowest = 0;
    for (std::size_t i = 1; i < hull.size(); ++i)
      if (turn(i) < turn(shallowest)) shallowest = i;
    if (turn(shallowest) >= min_turn) break;
    hull.erase(hull.begin() + std::ptrdiff_t(shallowest));
  }
  return hull;
}

}  // namespace ppf_detail

using ppf_detail::planarPatches;
using ppf_detail::rectangleHolds;
using ppf_detail::rectangularOutline;

// A view that shows one flat face gives point pairs nothing to go on: also lay each of the
// model's large faces onto each large scene patch (four turns about the normal). A patch smaller
// than a face is that face partly hidden: see addPartialFaceCandidates.
void PpfLocalizer::Impl::addFaceCandidates(const Object& object, const std::vector<ScenePoint>& cloud,
                                           std::vector<Candidate>& candidates) const {
  if (object.faces.empty()) return;
  const double step_o = object.model->distanceStep();
  // The three largest patches for whole faces. A partly hidden face is smaller: the largest
  // config.partial_face_patches patches that can be one of the object's faces partly hidden
  // (addPartialFaceCandidates lays a face onto them); larger planes (another box's face, a lid,
  // cut into pieces of the object's diameter) come first by size and would crowd it out.
  const auto patches = planarPatches(cloud, 0.5 * step_o, object.model->diameter(), 8,
                                     std::numeric_limits<std::size_t>::max());
  int partial_patches = 0;
  for (std::size_t k = 0; k < patches.size(); ++k) {
    const PlanarPatch& patch = patches[k];
    bool whole = false;
    for (std::size_t f = 0; k < 3 && f < object.faces.size(); ++f) {
      const PlanarPatch& face = object.faces[f];
      // The whole face in view, no more and no less (a partly seen face has other faces beside it).
      if (std::abs(patch.extent1 - face.extent1) > 0.25 * face.extent1 + 0.5 * step_o ||
          std::abs(patch.extent2 - face.extent2) > 0.25 * face.extent2 + 0.5 * step_o)
        continue;
      whole = true;
      for (int turn = 0; turn < 4; ++turn) {
        const double angle = turn * std::numbers::pi / 2;
        const Eigen::Vector3d s1 = std::cos(angle) * patch.axis1 + std::sin(angle) * patch.axis2;
        candidates.push_back(faceOnto(face, s1, patch.normal, patch.centroid));
      }
    }
    if (!whole && config.partial_face_candidates && partial_patches < config.partial_face_patches)
      partial_patches += int(addPartialFaceCandidates(object, patch, candidates));
    if (k >= 2 && (partial_patches >= config.partial_face_patches || !config.partial_face_candidates)) break;
  }
}

// X_CO that lays `face` with its first axis along `axis1_C`, its normal along `normal_C` and its
// centroid at `centroid_C`.
Candidate PpfLocalizer::Impl::faceOnto(const PlanarPatch& face, const Eigen::Vector3d& axis1_C,
                                       const Eigen::Vector3d& normal_C, const Eigen::Vector3d& centroid_C) {
  Eigen::Matrix3d S, F;
  S << axis1_C, normal_C.cross(axis1_C), normal_C;
  F << face.axis1, face.normal.cross(face.axis1), face.normal;
  const SO3d R = SO3d::projectFromMatrix(S * F.transpose());
  return {SE3d(R, centroid_C - R.matrix() * face.centroid), 0.0, {}};
}

// A face partly hidden shows some of its true sides in the patch's outline (the others are cut by
// the occluder or the image border). Each model face that can hold the patch is laid along each
// of the outline's three longest sides, inside it, with a corner at either end of the side and
// either of the face's sides along it; ICP and the verification then tell which of these fits.
// Returns whether any face was laid (the patch can be one of the object's faces partly hidden).
bool PpfLocalizer::Impl::addPartialFaceCandidates(const Object& object, const PlanarPatch& patch,
                                                  std::vector<Candidate>& candidates) const {
  const auto& outline = patch.outline;
  const std::size_t n = outline.size();
  if (n < 3) return false;
  const std::size_t before = candidates.size();
  const double step_o = object.model->distanceStep();
  std::vector<std::pair<double, std::size_t>> sides;  // (length, first corner), longest first
  for (std::size_t i = 0; i < n; ++i) sides.push_back({(outline[(i + 1) % n] - outline[i]).norm(), i});
  std::sort(sides.begin(), sides.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  if (sides.size() > 3) sides.resize(3);
  const auto in_camera = [&](const Eigen::Vector2d& q) {
    return Eigen::Vector3d(patch.axis1 * q.x() + patch.axis2 * q.y());
  };
  std::vector<Eigen::Vector2d> sizes_done;  // half-lengths of faces already laid (opposite faces repeat)
  for (const auto& face : object.faces) {
    // Half-lengths of a uniformly sampled rectangle: sqrt(3) x the standard deviations.
    const Eigen::Vector2d half(std::sqrt(3.0) * face.extent1, std::sqrt(3.0) * face.extent2);
    if (!rectangularOutline(face.outline)) continue;  // the corners below are a rectangle's
    if (half.y() < 2 * step_o) continue;              // a strip (of a curved side), not a face
    if (patch.extent1 > 1.15 * face.extent1 + 0.5 * step_o ||
        patch.extent2 > 1.15 * face.extent2 + 0.5 * step_o)
      continue;  // the patch does not fit in this face
    if (std::any_of(sizes_done.begin(), sizes_done.end(),
                    [&](const Eigen::Vector2d& h) { return (h - half).norm() < 0.1 * half.norm(); }))
      continue;
    sizes_done.push_back(half);
    for (const auto& [length, i] : sides) {
      if (length < std::max(3 * step_o, 0.6 * half.y())) break;
      const Eigen::Vector2d a = outline[i], b = outline[(i + 1) % n], e = (b - a) / length;
      const Eigen::Vector2d inward(-e.y(), e.x());  // the outline is counter-clockwise
      for (int along = 0; along < 2; ++along) {     // the face's first (0) or second (1) side along e
        const double h_along = half[along], h_across = half[1 - along];
        if (length > 2.3 * h_along + step_o) continue;  // the side is longer than the face's
        const Eigen::Vector3d e_C = in_camera(e);
        const Eigen::Vector3d axis1_C = along == 0 ? e_C : Eigen::Vector3d(e_C.cross(patch.normal));
        for (const Eigen::Vector2d& corner :
             {Eigen::Vector2d(a + h_along * e), Eigen::Vector2d(b - h_along * e)}) {
          const Eigen::Vector2d centre = corner + h_across * inward;
          // The seen part lies on the face: a placement that leaves some of it outside is wrong
          // before ICP (to one distance step: the outline's corners are sample points).
          if (!rectangleHolds(centre, e, h_along, h_across, outline, step_o)) continue;
          candidates.push_back(faceOnto(face, axis1_C, patch.normal, patch.centroid + in_camera(centre)));
          candidates.back().partial_face = true;
        }
      }
    }
  }
  return candidates.size() > before;
}

}  // namespace poseservo
