#pragma once
/// Locates the files of the project's data/ directory (panda.urdf, ...).

#include <string>

namespace poseservo {

/// Full path of `relative` (a file or a folder) inside the data directory: $POSESERVO_DATA_DIR if set, else
/// the installed share/poseservo, else the source tree's data/. Throws InputError listing the places searched
/// if the file is in none of them.
std::string dataPath(const std::string& relative);

/// Full path of `relative` inside the reference data kept beside the project (never shipped with
/// it): $POSESERVO_SHARED_DATA if set, else ../shared/data from the working directory, else
/// ../shared/data next to the source tree. Empty when it is in none of them (callers fall back or
/// skip, saying so).
std::string sharedDataPath(const std::string& relative);

}  // namespace poseservo
