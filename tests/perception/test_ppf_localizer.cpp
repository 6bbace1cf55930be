// Mesh-only PPF localizer end to end on rendered frames: found, accurate, the same on two
// threads, surfaces given to one object, screened clusters, the score, the colour gate, near flips,
// partly hidden faces, absent objects, two instances, hints, and bad input; the RGB localizer.
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/rgb_localizer.hpp"

#include <algorithm>
#include <functional>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::BoxScene;
using test::boxWithSlab;
using test::rotationErrorDeg;
using test::translationError;

// A table scene with the box, a can and a ball; the box is the object looked for.
struct TableScene : BoxScene {
  std::shared_ptr<const PpfModel> box_ppf = std::make_shared<const PpfModel>(PpfModel::build(*mesh));
  std::shared_ptr<const ViewModel> box_views = test::boxModel(*mesh);
  int can = -1;
  TableScene() {
    can = scene.addInstance(scene.addMesh(std::make_shared<const TriangleMesh>(loadObject("labelled_can"))),
                            SE3d::fromTranslation({0.14, 0.1, 0.051}));
    scene.addSphere(0.04, SE3d::fromTranslation({-0.12, -0.12, 0.04}));
    scene.commit();
  }
};

// The table scene with the can's models too: two objects to look for.
struct TableSceneWithCanModel : TableScene {
  std::shared_ptr<const TriangleMesh> can_mesh =
      std::make_shared<const TriangleMesh>(loadObject("labelled_can"));
  std::shared_ptr<const PpfModel> can_ppf = std::make_shared<const PpfModel>(PpfModel::build(*can_mesh));
  std::shared_ptr<const ViewModel> can_views = test::boxModel(*can_mesh);
};

TEST(PpfLocalizer, FindsTheBoxOnAClutteredTableFromSeveralViews) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  int found = 0;
  const double azimuths[] = {0.3, 1.4, 2.6, 4.0, 5.3};
  for (double azimuth : azimuths) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto detections = localizer.detect(frame);
    ASSERT_LE(detections.size(), 1u);
    if (detections.empty()) continue;
    EXPECT_EQ(detections[0].obj_id, 7);
    EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_GT(detections[0].score, localizer.config().min_score);
    const PoseVerification truth = localizer.verify(7, X_CO, frame);
    EXPECT_GT(truth.depth_agreement, 0.9);
    // The pose turned by half a turn about the camera axis fits the depth but not the colours.
    const SE3d flipped = X_CO * s.box_ppf->shapeSymmetries()[1];
    EXPECT_LT(localizer.verify(7, flipped, frame).color_agreement, truth.color_agreement);
    // Shifted by 5 cm it fits nothing.
    EXPECT_LT(localizer.verify(7, SE3d::fromTranslation({0.05, 0, 0}) * X_CO, frame).score, 0.3);
    ++found;
  }
  EXPECT_GE(found, 4);
  EXPECT_GT(localizer.timing().scene_points, 100);
}

// Two threads (the scene's pixels and normals split in order, the reference points dealt out in
// turn, the objects clustered side by side, candidates verified and detections refined in
// parallel) find exactly what one thread finds: the box and the can looked for on three views; so
// do the objects one by one (under a time budget) rather than all voted first. And detectOnly
// looks for the objects asked for only.
TEST(PpfLocalizer, TwoVotingThreadsFindExactlyWhatOneFinds) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  PpfLocalizer one(s.camera, config);
  config.threads = 2;
  PpfLocalizer two(s.camera, config);
  config.time_budget_ms = 1e6;  // never reached
  PpfLocalizer one_by_one(s.camera, config);
  for (PpfLocalizer* localizer : {&one, &two, &one_by_one}) {
    localizer->addObject(7, s.box_ppf, s.box_views);
    localizer->addObject(8, s.can_ppf, s.can_views);
  }
  int detections = 0;
  for (double azimuth : {0.3, 2.6, 4.0}) {
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), nullptr);
    const auto a = one.detect(frame);
    for (PpfLocalizer* other : {&two, &one_by_one}) {
      const auto b = other->detect(frame);
      ASSERT_EQ(a.size(), b.size()) << azimuth;
      for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].obj_id, b[i].obj_id);
        EXPECT_EQ(a[i].X_CO.matrix(), b[i].X_CO.matrix()) << azimuth;
        EXPECT_EQ(a[i].score, b[i].score);
      }
      EXPECT_EQ(one.timing().scene_points, other->timing().scene_points);
      EXPECT_EQ(one.timing().votes, other->timing().votes);
    }
    detections += int(a.size());
  }
  EXPECT_GE(detections, 4);  // most of the six (object, view) pairs found
  // Only the objects asked for (the BOP-19 protocol gives each image's targets).
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  const auto all = two.detect(frame), only_can = two.detectOnly(frame, {8});
  ASSERT_EQ(std::count_if(all.begin(), all.end(), [](const Detection& d) { return d.obj_id == 8; }), 1);
  ASSERT_EQ(only_can.size(), 1u);
  EXPECT_EQ(only_can[0].obj_id, 8);
  EXPECT_THROW(two.detectOnly(frame, {99}), InvalidArgument);
  EXPECT_TRUE(two.detectOnly(frame, {}).empty());  // an image without targets: nothing looked for
}

// One surface, one object: the box known twice (ids 7 and 8, the same model) is one detection, the
// first id's (equal scores keep the objects' order); judged alone, each id detects it. The can, on
// a surface of its own, is found either way.
TEST(PpfLocalizer, ASurfaceExplainedByOneDetectionIsNotGivenToAnotherObject) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  config.threads = 2;
  PpfLocalizer exclusive(s.camera, config);
  config.max_shared_support = 1;
  PpfLocalizer alone(s.camera, config);
  for (PpfLocalizer* localizer : {&exclusive, &alone}) {
    localizer->addObject(7, s.box_ppf, s.box_views);
    localizer->addObject(8, s.box_ppf, s.box_views);
    localizer->addObject(9, s.can_ppf, s.can_views);
  }
  const auto ids = [](const std::vector<Detection>& d) {
    std::vector<int> out;
    for (const Detection& x : d) out.push_back(x.obj_id);
    return out;
  };
  int views = 0;
  for (double azimuth : {0.3, 2.6}) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto one = exclusive.detect(frame), both = alone.detect(frame);
    const std::vector<int> both_ids = ids(both);
    if (std::count(both_ids.begin(), both_ids.end(), 7) == 0) continue;  // the box not found here
    ++views;
    EXPECT_EQ(both_ids, (std::vector<int>{7, 8, 9})) << azimuth;
    EXPECT_EQ(ids(one), (std::vector<int>{7, 9})) << azimuth;
    EXPECT_LT(translationError(one[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_EQ(one[0].X_CO.matrix(), both[0].X_CO.matrix()) << azimuth;
  }
  EXPECT_GE(views, 1);
}

// Scene pairs of one reference point that share a feature key and a scene angle bin vote once
// (Hinterstoisser et al. 2016): fewer votes, the same box found. The support plane goes before
// the normals are estimated: the table is most of the points without its removal.
TEST(PpfLocalizer, VotingOncePerBinCastsFewerVotesAndFindsTheSameBox) {
  TableScene s;
  PpfLocalizerConfig once, every, with_table;
  every.vote_once_per_bin = false;
  with_table.remove_support_plane = false;
  PpfLocalizer a(s.camera, once), b(s.camera, every), c(s.camera, with_table);
  for (PpfLocalizer* localizer : {&a, &b, &c}) localizer->addObject(7, s.box_ppf, s.box_views);
  int found = 0;
  for (double azimuth : {0.3, 2.6, 4.0}) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto with_once = a.detect(frame), without = b.detect(frame);
    EXPECT_LT(a.timing().votes, b.timing().votes) << azimuth;
    EXPECT_GT(a.timing().votes, b.timing().votes / 10) << azimuth;
    EXPECT_EQ(a.timing().scene_points, b.timing().scene_points);
    c.detect(frame);
    EXPECT_LT(2 * a.timing().scene_points, c.timing().scene_points) << azimuth;
    if (with_once.empty() || without.empty()) continue;
    EXPECT_LT(translationError(with_once[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(with_once[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_LT(translationError(with_once[0].X_CO, without[0].X_CO), 0.01) << azimuth;
    ++found;
  }
  EXPECT_GE(found, 2);
}

// The detection score is the logistic of the verification's terms (by hand), near 1 for the true
// The can seen from around the box, partly or wholly behind it. With the clusters screened (the
// 24 heaviest refined, and the 12 best fitting of the next 136 as they are) it is found where at
// least 30 % of it is in view, as with the heaviest clusters alone. Screening that keeps none of
// the screened clusters changes nothing.
TEST(PpfLocalizer, ScreenedClustersFindThePartlyHiddenCanAsTheHeaviestDo) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  config.min_score = 0;
  PpfLocalizer screened(s.camera, config);
  ASSERT_GT(config.screened_clusters, config.verified_clusters);
  config.screened_verified = 0;
  PpfLocalizer keeping_none(s.camera, config);
  config.screened_clusters = 0;
  PpfLocalizer heaviest(s.camera, config);
  for (PpfLocalizer* localizer : {&screened, &keeping_none, &heaviest})
    localizer->addObject(8, s.can_ppf, s.can_views);
  int views = 0, found_screened = 0, found_heaviest = 0;
  for (double azimuth = 3.0; azimuth < 5.0; azimuth += 0.1) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.35);
    const RgbdFrame frame = s.render(X_WC, nullptr);
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(s.can);
    const auto near = [&](const std::vector<Detection>& d) {
      return !d.empty() && translationError(d[0].X_CO, X_CO) < 0.01;
    };
    const auto a = screened.detect(frame), b = keeping_none.detect(frame), c = heaviest.detect(frame);
    ASSERT_EQ(b.size(), c.size()) << azimuth;
    for (std::size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i].X_CO.matrix(), c[i].X_CO.matrix()) << azimuth;
    if (screened.verify(8, X_CO, frame).visible_fraction < 0.3) continue;
    ++views, found_screened += near(a), found_heaviest += near(c);
  }
  EXPECT_GE(views, 10);
  EXPECT_GE(found_screened, views - 1);
  EXPECT_GE(found_screened, found_heaviest - 1);
}

// pose and near 0 a few centimetres off; zero weights give exactly one half.
TEST(PpfLocalizer, TheScoreIsTheProbabilityFromTheVerificationTerms) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), &X_CO);
  const auto& w = localizer.config().score_weights;
  const PoseVerification v = localizer.verify(7, X_CO, frame);
  const double z = w[0] + w[1] * v.depth_agreement + w[2] * v.edge_agreement + w[3] * v.visible_fraction +
                   w[4] * v.color_agreement + w[5] * v.visible_fraction * v.color_agreement;
  EXPECT_NEAR(v.confidence, 1 / (1 + std::exp(-z)), 1e-12);
  EXPECT_GT(v.confidence, 0.9);
  EXPECT_LT(localizer.verify(7, SE3d::fromTranslation({0.04, 0, 0}) * X_CO, frame).confidence, 0.1);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_NEAR(detections[0].score, localizer.verify(7, detections[0].X_CO, frame).confidence, 1e-12);
  PpfLocalizerConfig flat;
  flat.score_weights = {0, 0, 0, 0, 0, 0};
  PpfLocalizer indifferent(s.camera, flat);
  indifferent.addObject(7, s.box_ppf, s.box_views);
  EXPECT_EQ(indifferent.verify(7, X_CO, frame).confidence, 0.5);
}

// lastCandidates: every colour-checked pose of the last call, best first by the score the
// detection carries; without the tracker refinement the detection is the first of them. A call
// that looks for nothing leaves none.
TEST(PpfLocalizer, TheLastCandidatesAreTheScoredPosesWithTheDetectionFirst) {
  TableScene s;
  PpfLocalizerConfig config;
  config.tracker_refinement = false;
  PpfLocalizer localizer(s.camera, config);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(1.4, 0.7), &X_CO);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  const auto& candidates = localizer.lastCandidates();
  ASSERT_GE(candidates.size(), 2u);
  EXPECT_LE(candidates.size(), std::size_t(config.color_candidates + 4));  // clusters, partial faces
  EXPECT_TRUE(candidates[0].X_CO.matrix() == detections[0].X_CO.matrix());
  EXPECT_EQ(candidates[0].check.confidence, detections[0].score);
  EXPECT_FALSE(candidates[0].partial_face);  // a confident cluster comes first
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    EXPECT_EQ(candidates[i].obj_id, 7);
    if (i > 0) {
      if (candidates[i].partial_face == candidates[i - 1].partial_face) {
        EXPECT_LE(candidates[i].check.confidence, candidates[i - 1].check.confidence) << i;
      }
      EXPECT_GE(candidates[i].partial_face, candidates[i - 1].partial_face) << i;
    }
    EXPECT_NEAR(candidates[i].check.confidence, localizer.verify(7, candidates[i].X_CO, frame).confidence,
                1e-12)
        << i;
  }
  EXPECT_LT(translationError(candidates[0].X_CO, X_CO), 0.01);
  localizer.detectOnly(frame, {});
  EXPECT_TRUE(localizer.lastCandidates().empty());
}

// The box's localizer with the default config, and one with `change` applied to it.
std::pair<PpfLocalizer, PpfLocalizer> boxLocalizers(const TableScene& s,
                                                    const std::function<void(PpfLocalizerConfig&)>& change) {
  PpfLocalizerConfig config;
  PpfLocalizer plain(s.camera, config);
  change(config);
  PpfLocalizer changed(s.camera, config);
  for (PpfLocalizer* localizer : {&plain, &changed}) localizer->addObject(7, s.box_ppf, s.box_views);
  return {std::move(plain), std::move(changed)};
}

// The colour gate: the box votes only with points its texture can show, so the can and the ball
// beside it mostly drop out of its vote, and it is found as without the gate; without a colour
// image the gate does not apply.
TEST(PpfLocalizer, TheColourGateVotesWithTheObjectsColoursOnlyAndFindsTheSame) {
  TableScene s;
  auto [gated, open] = boxLocalizers(s, [](PpfLocalizerConfig& c) { c.color_gate = false; });
  for (double azimuth : {0.3, 2.6}) {
    SE3d X_CO;
    RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto a = gated.detect(frame), b = open.detect(frame);
    ASSERT_EQ(a.size(), 1u) << azimuth;
    ASSERT_EQ(b.size(), 1u) << azimuth;
    EXPECT_LT(translationError(a[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(a[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_LT(translationError(a[0].X_CO, b[0].X_CO), 0.005) << azimuth;
    const int gated_points = gated.timing().voting_points, all_points = open.timing().voting_points;
    // The table's and the distractors' points go (the box's colour points average its print over
    // a pixel's footprint, so the blends at its edges are plausible colours too: ~9 % go here).
    EXPECT_LT(gated_points, 0.95 * all_points) << azimuth;
    EXPECT_GT(gated_points, 0.2 * all_points) << azimuth;  // the box's own points stay
    frame.color = cv::Mat();
    gated.detect(frame), open.detect(frame);
    EXPECT_EQ(gated.timing().voting_points, open.timing().voting_points) << azimuth;
  }
}

// The slab-topped box on the table, seen from around: the shape barely tells it from its flips
// about the horizontal axes, the print does. Views where the vote alone places it upside down are
// turned right by the near flips; none is turned wrong.
TEST(PpfLocalizer, TheNearFlipsTurnUpsideDownPlacementsRight) {
  BoxScene s;
  const auto mesh = std::make_shared<const TriangleMesh>(boxWithSlab());
  s.scene.setVisible(s.box, false);
  const int slab_box = s.scene.addInstance(s.scene.addMesh(mesh), SE3d::fromTranslation({0, 0, 0.11}));
  s.scene.commit();
  const auto ppf = std::make_shared<const PpfModel>(PpfModel::build(*mesh));
  const auto views = test::boxModel(*mesh);
  PpfLocalizerConfig config;
  PpfLocalizer localizer(s.camera, config);
  config.flip_candidates = 0;
  PpfLocalizer without(s.camera, config);
  for (PpfLocalizer* l : {&localizer, &without}) l->addObject(3, ppf, views);
  int right = 0, right_without = 0, views_seen = 0;
  for (double azimuth = 0.2; azimuth < 6.2; azimuth += 0.5) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.5);
    const RgbdFrame frame = s.render(X_WC, nullptr);
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(slab_box);
    const auto a = localizer.detect(frame), b = without.detect(frame);
    ++views_seen;
    const auto isRight = [&](const std::vector<Detection>& d) {
      return d.size() == 1 && translationError(d[0].X_CO, X_CO) < 0.01 &&
             rotationErrorDeg(d[0].X_CO, X_CO) < 5;
    };
    right += isRight(a);
    right_without += isRight(b);
    EXPECT_TRUE(isRight(a) || !isRight(b)) << azimuth;  // never turned wrong
  }
  EXPECT_EQ(right, views_seen);
  EXPECT_LT(right_without, right);
}

// The box standing on the table, seen from 57 degrees up: along its bottom edge the table continues past
// the silhouette at the box's own depth. With support_contact the silhouette check says nothing
// there (the box meets its support); without it those contour points count against the truth.
// A pose lifted 3 cm off the table gets no such allowance.
TEST(PpfLocalizer, TheSilhouetteCheckExpectsTheTableWhereAnObjectStandsOnIt) {
  TableScene s;
  auto [localizer, without] = boxLocalizers(s, [](PpfLocalizerConfig& c) { c.support_contact = false; });
  for (double azimuth : {0.3, 2.6}) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 1.0);
    SE3d X_CO;
    const RgbdFrame frame = s.render(X_WC, &X_CO);
    const PoseVerification with_contact = localizer.verify(7, X_CO, frame),
                           plain = without.verify(7, X_CO, frame);
    EXPECT_LT(plain.edge_agreement, 0.9) << azimuth;
    EXPECT_GT(with_contact.edge_agreement, plain.edge_agreement + 0.05) << azimuth;
    EXPECT_GT(with_contact.edge_agreement, 0.95) << azimuth;
    EXPECT_EQ(with_contact.depth_agreement, plain.depth_agreement);
    // Lifted off the table, its bottom edge is no contact: the same as without the allowance.
    const SE3d lifted = X_WC.inverse() * SE3d::fromTranslation({0, 0, 0.03}) * X_WC * X_CO;
    EXPECT_EQ(localizer.verify(7, lifted, frame).edge_agreement,
              without.verify(7, lifted, frame).edge_agreement);
    // And the detection is the truth.
    const auto detections = localizer.detect(frame);
    ASSERT_EQ(detections.size(), 1u) << azimuth;
    EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01) << azimuth;
  }
}

TEST(PpfLocalizer, ABoxSeenFromStraightAboveIsPlacedByItsTopFace) {
  // One plane in view: point pairs alone cannot place it; the model's faces laid on the patch can.
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.4, 1.5), &X_CO);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.005);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 2.0);
}

// The box lying on its largest face, seen from straight above with the image border cutting that
// face.
struct BoxOnItsFaceScene : TableScene {
  BoxOnItsFaceScene() {
    scene.setPose(box, SE3d(SO3d::exp(Eigen::Vector3d(M_PI / 2, 0, 0)), Eigen::Vector3d(0, 0, 0.03)));
    scene.commit();
  }
  RgbdFrame cutView(SE3d* X_CO) {
    return render(SE3d::fromTranslation({0.25, 0, 0}) * BoxScene::cameraPose(0.3, 1.55), X_CO);
  }
};

// The face is laid along the visible part's sides as well, but where a cluster places the box
// confidently, those candidates come after it and the detection is the one found without them.
TEST(PpfLocalizer, PartialFaceCandidatesComeAfterAConfidentCluster) {
  BoxOnItsFaceScene s;
  auto [localizer, whole_faces_only] =
      boxLocalizers(s, [](PpfLocalizerConfig& c) { c.partial_face_candidates = false; });
  SE3d X_CO;
  const RgbdFrame frame = s.cutView(&X_CO);
  EXPECT_LT(localizer.verify(7, X_CO, frame).visible_fraction, 0.8);  // the border cuts the face
  const auto detections = localizer.detect(frame), without = whole_faces_only.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  ASSERT_EQ(without.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 3.0);
  EXPECT_LT(translationError(detections[0].X_CO, without[0].X_CO), 1e-9);
  const auto& candidates = localizer.lastCandidates();
  EXPECT_TRUE(
      std::any_of(candidates.begin(), candidates.end(), [](const auto& c) { return c.partial_face; }));
  EXPECT_TRUE(std::none_of(whole_faces_only.lastCandidates().begin(), whole_faces_only.lastCandidates().end(),
                           [](const auto& c) { return c.partial_face; }));
}

// A small face fits a larger plane in many places as well as its own, and only colour tells them
// apart: the colour checks of the partial-face candidates go to distinct places, one each. (Here
// the box's one partly seen face gives one place; the ten-object scenes of docs/LOCALIZER.md show
// what the rule is for: a gelatin box's top beside a can's lid and a cracker box's face.)
TEST(PpfLocalizer, ThePartialFaceColourChecksGoToDistinctPlaces) {
  BoxOnItsFaceScene s;
  auto [one_per_place, four_per_place] =
      boxLocalizers(s, [](PpfLocalizerConfig& c) { c.partial_face_orientations_per_placement = 4; });
  const RgbdFrame frame = s.cutView(nullptr);
  const double nms = one_per_place.config().nms_distance * s.box_ppf->diameter();
  const auto places_shared = [&](const PpfLocalizer& localizer) {
    std::vector<Eigen::Vector3d> placed;
    int shared = 0;
    for (const auto& c : localizer.lastCandidates()) {
      if (!c.partial_face) continue;
      shared += int(std::any_of(placed.begin(), placed.end(), [&](const Eigen::Vector3d& t) {
        return (t - c.X_CO.translation()).norm() < nms;
      }));
      placed.push_back(c.X_CO.translation());
    }
    return std::pair{int(placed.size()), shared};
  };
  ASSERT_EQ(one_per_place.detect(frame).size(), 1u);
  ASSERT_EQ(four_per_place.detect(frame).size(), 1u);
  const auto [checked_one, shared_one] = places_shared(one_per_place);
  const auto [checked_four, shared_four] = places_shared(four_per_place);
  EXPECT_GE(checked_one, 1);
  EXPECT_EQ(shared_one, 0);
  EXPECT_GT(checked_four, checked_one);
  EXPECT_GT(shared_four, 0);  // without the rule the checks crowd into few places
}

TEST(PpfLocalizer, AnAbsentObjectIsNotFound) {
  TableScene s;
  s.scene.setVisible(s.box, false);
  s.scene.commit();
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  int false_positives = 0;
  for (double azimuth : {0.3, 2.0, 4.1})
    false_positives += int(localizer.detect(s.render(BoxScene::cameraPose(azimuth, 0.7), nullptr)).size());
  EXPECT_EQ(false_positives, 0);
}

TEST(PpfLocalizer, TwoInstancesAreBothFound) {
  TableScene s;
  s.scene.setPose(s.can, SE3d(SO3d::rotZ(0.8), Eigen::Vector3d(0.02, 0.2, 0.11)));
  s.scene.setVisible(s.can, false);
  const int second =
      s.scene.addInstance(s.scene.addMesh(s.mesh), SE3d(SO3d::rotZ(0.3), Eigen::Vector3d(0.0, 0.18, 0.11)));
  s.scene.commit();
  PpfLocalizerConfig config;
  config.max_instances = 3;
  PpfLocalizer localizer(s.camera, config);
  localizer.addObject(1, s.box_ppf, s.box_views);
  const SE3d X_WC = BoxScene::cameraPose(0.4, 1.1) * SE3d::fromTranslation({0.0, -0.06, -0.15});
  const auto detections = localizer.detect(s.render(X_WC, nullptr));
  const SE3d truths[] = {X_WC.inverse() * s.scene.pose(s.box), X_WC.inverse() * s.scene.pose(second)};
  int matched = 0;
  for (const auto& truth : truths)
    for (const auto& d : detections) matched += translationError(d.X_CO, truth) < 0.01;
  const RgbdFrame frame = s.render(X_WC, nullptr);
  EXPECT_EQ(matched, 2) << detections.size() << " detections; scores of the truths "
                        << localizer.verify(1, truths[0], frame).score << ", "
                        << localizer.verify(1, truths[1], frame).score;
}

TEST(PpfLocalizer, HintsRestrictTheSearchAndSeedIt) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), &X_CO);
  // A prediction 1.5 cm and 4 degrees off: found near the truth.
  LocalizerHint near{
      7, std::nullopt,
      X_CO * SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0.01, -0.011, 0, 0, 0.07, 0).finished())};
  auto detections = localizer.detect(frame, {near});
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.005);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 2.0);
  const int all_points = localizer.timing().scene_points;
  // A prediction 60 cm to the side, on the empty table: only points there vote, nothing is found.
  LocalizerHint far{7, std::nullopt,
                    SE3d::fromTranslation(X_CO.rotationMatrix() * Eigen::Vector3d(0.6, 0, 0)) * X_CO};
  EXPECT_TRUE(localizer.detect(frame, {far}).empty());
  // A box around the can's pixels only: the box is not there.
  const SE3d X_CK = BoxScene::cameraPose(0.3, 0.7).inverse() * s.scene.pose(s.can);
  const Eigen::Vector2d can_pixel = s.camera.project(X_CK.translation());
  LocalizerHint can_box{7, std::array<int, 4>{int(can_pixel.x()) - 25, int(can_pixel.y()) - 35, 50, 70},
                        std::nullopt};
  EXPECT_TRUE(localizer.detect(frame, {can_box}).empty());
  // Hints for another object leave this one's search alone.
  EXPECT_EQ(localizer.detect(frame, {LocalizerHint{99, std::nullopt, X_CO}}).size(), 1u);
  EXPECT_EQ(localizer.timing().scene_points, all_points);
}

TEST(PpfLocalizer, BadInputGivesClearErrorsOrNothing) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  EXPECT_TRUE(localizer.detect(s.render(BoxScene::cameraPose(0.3, 0.7), nullptr)).empty());  // no objects yet
  localizer.addObject(7, s.box_ppf, s.box_views);
  EXPECT_THROW(localizer.addObject(7, s.box_ppf, s.box_views), InvalidArgument);
  EXPECT_THROW(localizer.addObject(8, nullptr, s.box_views), InvalidArgument);
  RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  RgbdFrame empty = frame;
  empty.depth = cv::Mat();
  EXPECT_THROW(localizer.detect(empty), InvalidArgument);
  RgbdFrame small = frame;
  small.depth = cv::Mat(240, 320, CV_32F, cv::Scalar(0.5));
  try {
    localizer.detect(small);
    FAIL() << "expected a size error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
  }
  RgbdFrame zeros = frame;
  zeros.depth = cv::Mat(frame.depth.size(), CV_32F, cv::Scalar(0));
  EXPECT_TRUE(localizer.detect(zeros).empty());
  RgbdFrame nans = frame;
  nans.depth = cv::Mat(frame.depth.size(), CV_32F, cv::Scalar(std::nan("")));
  EXPECT_TRUE(localizer.detect(nans).empty());
  RgbdFrame depth_only = frame;
  depth_only.color = cv::Mat();
  for (const auto& d : localizer.detect(depth_only)) EXPECT_TRUE(d.X_CO.allFinite());
  EXPECT_THROW(localizer.localize(LocalizerInput{}), InvalidArgument);
  EXPECT_THROW(localizer.verify(99, SE3d(), frame), InvalidArgument);
  EXPECT_EQ(localizer.verify(7, SE3d::fromTranslation({std::nan(""), 0, 0}), frame).score, 0.0);
}

TEST(RgbLocalizer, FindsTheCanFromColourAloneNearTheTruthAndRejectsBadInput) {
  // The weaker mode: the can's red label segments it; distance from its silhouette area.
  TableScene s;
  s.scene.setVisible(s.box, false);
  s.scene.commit();
  const TriangleMesh can = loadObject("labelled_can");
  auto can_ppf = std::make_shared<const PpfModel>(PpfModel::build(can));
  RgbLocalizer localizer(s.camera);
  localizer.addObject(2, can_ppf, test::boxModel(can));
  int close = 0;
  for (double azimuth : {0.3, 1.2, 2.0, 3.0, 4.1, 5.2}) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.7);
    RgbdFrame frame = s.render(X_WC, nullptr);
    frame.depth = cv::Mat();
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(s.can);
    const auto detections = localizer.detect(frame);
    ASSERT_LE(detections.size(), 1u);
    if (detections.empty()) continue;
    EXPECT_EQ(detections[0].obj_id, 2);
    // Along the image plane the blob pins it down; along the ray only the silhouette area does.
    const Eigen::Vector3d error = detections[0].X_CO.translation() - X_CO.translation();
    close += error.head<2>().norm() < 0.02 && std::abs(error.z()) < 0.08;
    std::printf("RGB-only at azimuth %.1f: error %.1f mm across, %.1f mm along the ray, score %.2f\n",
                azimuth, 1000 * error.head<2>().norm(), 1000 * error.z(), detections[0].score);
  }
  EXPECT_GE(close, 2);
  RgbdFrame no_color = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  no_color.color = cv::Mat();
  EXPECT_THROW(localizer.detect(no_color), InvalidArgument);
  TriangleMesh grey = loadObject("textured_box");
  grey.material.texture = cv::Mat();
  grey.material.diffuse = Eigen::Vector3f(0.5f, 0.5f, 0.5f);
  EXPECT_THROW(
      localizer.addObject(3, std::make_shared<const PpfModel>(PpfModel::build(grey)), test::boxModel(grey)),
      InvalidArgument);
}

TEST(PpfLocalizer, ConfigValuesOutOfRangeAreRefusedByName) {
  const PinholeCamerad camera(CameraIntrinsics{64, 48, 60, 60, 31.5, 23.5, {}});
  const std::vector<std::pair<std::function<void(PpfLocalizerConfig&)>, std::string>> cases{
      {[](PpfLocalizerConfig& c) { c.scene_sampling_step = 1e-9; }, "scene_sampling_step"},
      {[](PpfLocalizerConfig& c) { c.min_score = 5; }, "min_score must be in [0, 1], got 5"},
      {[](PpfLocalizerConfig& c) { c.verified_clusters = -3; }, "verified_clusters"},
      {[](PpfLocalizerConfig& c) { c.screened_clusters = -1; }, "screened_clusters"},
      {[](PpfLocalizerConfig& c) { c.screened_verified = -2; }, "screened_verified"},
      {[](PpfLocalizerConfig& c) { c.max_depth = std::nan(""); }, "max_depth"},
      {[](PpfLocalizerConfig& c) { c.reference_stride = 0; }, "reference_stride"},
      {[](PpfLocalizerConfig& c) { c.peak_fraction = 0; }, "peak_fraction"},
      {[](PpfLocalizerConfig& c) { c.min_visible_fraction = 1.5; }, "min_visible_fraction"},
      {[](PpfLocalizerConfig& c) { c.time_budget_ms = -1; }, "time_budget_ms"},
      {[](PpfLocalizerConfig& c) { c.threads = 0; }, "threads"},
      {[](PpfLocalizerConfig& c) { c.color_gate_fraction = 2; }, "color_gate_fraction"},
      {[](PpfLocalizerConfig& c) {
         c.score_weights = {1, 2};
       },
       "score_weights must be 6 finite numbers"},
      {[](PpfLocalizerConfig& c) { c.score_weights[3] = std::nan(""); }, "score_weights"},
  };
  for (const auto& [edit, expected] : cases) {
    PpfLocalizerConfig config;
    edit(config);
    try {
      PpfLocalizer localizer(camera, config);
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(PpfLocalizer(camera, PpfLocalizerConfig{}));
}

static_assert(LocalizerLike<PpfLocalizer>);
static_assert(LocalizerLike<RgbLocalizer>);

}  // namespace
}  // namespace poseservo
