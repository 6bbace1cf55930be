#pragma once
/// Files that are complete or absent: written to `<path>.part.<pid>.<n>`, flushed, checked and
/// renamed, so a full disk, a read-only folder or a run stopped midway never leaves a truncated
/// file that looks finished. Each writer (thread or process) has its own temporary and probe
/// names, so runs writing into one folder at once do not collide; of two writers of one path, the
/// last rename wins and the file is whole either way.
#include <string>

namespace poseservo {

/// Writes `text` to `path` through a temporary file and a rename; throws InputError naming the
/// path when it cannot be written completely (the temporary file is removed).
void writeFileAtomically(const std::string& path, const std::string& text);

/// Creates `dir` and its parents if needed; InputError naming it when that fails.
void createFolder(const std::string& dir);

/// Creates `dir` if needed and writes and removes a probe file in it: a results folder that cannot
/// be written fails before a long run, not after it (InputError naming the folder).
void requireWritableFolder(const std::string& dir);

/// requireWritableFolder for the folder `path` will be written in ('.' for a bare file name).
void requireWritableParent(const std::string& path);

}  // namespace poseservo
