#pragma once
/// Size checks at the entry of the robot algorithms, as Pinocchio's: q has nq entries, v, a and τ
/// nv, a frame id names a frame of the model, and the Data was made for a model of this size.
/// A mismatch throws InvalidArgument naming the algorithm, the argument and both sizes; a match
/// costs a few compares (the throw is out of line).
#include <cstddef>

#include "poseservo/robot/model.hpp"

namespace poseservo::robot::detail {

[[noreturn]] void throwSizeMismatch(const char* function, const char* argument, long got, long expected);

inline void checkSize(long got, long expected, const char* function, const char* argument) {
  if (got != expected) [[unlikely]]
    throwSizeMismatch(function, argument, got, expected);
}

template <class S>
inline void checkData(const Model<S>& model, const Data<S>& data, const char* function) {
  if (long(data.oMi.size()) != long(model.njoints) || long(data.oMf.size()) != long(model.frames.size()))
      [[unlikely]]
    throwSizeMismatch(function, "data (joints)", long(data.oMi.size()), long(model.njoints));
}

template <class S>
inline void checkFrame(const Model<S>& model, int frame_id, const char* function) {
  if (frame_id < 0 || std::size_t(frame_id) >= model.frames.size()) [[unlikely]]
    throwSizeMismatch(function, "frame_id (must be below the frame count)", frame_id,
                      long(model.frames.size()));
}

}  // namespace poseservo::robot::detail
