// The output folder's transaction: DIR checked before any work, the results
// written into a sibling staging folder, and the staging folder exchanged
// for DIR in one atomic step only when everything is written and durable.
#pragma once

#include <filesystem>
#include <string>

namespace biasreg::app {

/// Makes a directory's entries durable; with `whole_file_system`, also every
/// file written in it (one syncfs costs one journal commit, where an fsync per
/// file costs one each).
void sync_directory(const std::filesystem::path& dir, bool whole_file_system = false);

/// The whole file or an exception naming it and the OS error: every write
/// checked (a short write continued, EINTR retried), then close, so a full
/// disk or a file-size limit never leaves a cut file behind a successful
/// exit.  Durability comes once for the whole directory (StagedDirectory).
void write_text(const std::filesystem::path& path, const std::string& text);

/// DIR as the run will write it, checked before any work: not '.', '..', '/',
/// the working directory or one of its ancestors, not a file, and (unless
/// `force`) not a folder of someone else's files: an earlier output has a
/// summary.json.  Throws InputError (field --out).
std::filesystem::path checked_out_dir(const std::string& out_dir, bool force);

/// Refuses a file that replacing DIR (`target`, given as `out_dir`) would
/// delete: the config, a checkpoint.  `what` names it in the message
/// ("the config 'res/my.toml' is inside --out 'res', which the run replaces").
void check_outside(const std::filesystem::path& target, const std::string& out_dir,
                   const std::string& file, const std::string& what);

/// A sibling temporary directory that replaces DIR in one atomic exchange only
/// when everything is written; removed otherwise (error, exception, signal),
/// together with any parent folder made for it.
class StagedDirectory {
 public:
  explicit StagedDirectory(const std::filesystem::path& target);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;
  const std::filesystem::path& path() const { return staging_; }

  /// Returns false when the old DIR could not be removed after the exchange
  /// (the new results are in place; the leftover is named on stderr).
  bool commit();

 private:
  void remove_created();
  std::filesystem::path target_;
  std::filesystem::path staging_;
  std::filesystem::path created_;
  bool committed_ = false;
};

}  // namespace biasreg::app
