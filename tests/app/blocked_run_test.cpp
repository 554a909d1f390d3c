// DESIGN 5: blocks merged in block order; a run saved after any block and
// restored ends with the same bits; the checkpoint file round trip and its
// refusals.
#include "app/run/blocked_run.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <random>

#include "app/app_test_helpers.hpp"
#include "app/config/run_config.hpp"
#include "app/io/input_error.hpp"
#include "app/run/checkpoint.hpp"
#include "app/run/general_monte_carlo.hpp"
#include "app/run/running_stats.hpp"

namespace biasreg::app {
namespace {

std::vector<Eigen::Vector2d> samples(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(3.0, 2.0);
  std::vector<Eigen::Vector2d> out;
  for (int i = 0; i < n; ++i) {
    const double a = normal(rng);
    out.emplace_back(a, 0.5 * a + normal(rng));
  }
  return out;
}

TEST(RunningMoments, MergedBlocksEqualOneSequentialFoldToRounding) {
  const auto xs = samples(1000, 1);
  RunningMoments<2> sequential, merged;
  for (const auto& x : xs) sequential.add(x);
  for (std::size_t first = 0; first < xs.size(); first += 37) {  // uneven blocks
    RunningMoments<2> block;
    for (std::size_t i = first; i < std::min(xs.size(), first + 37); ++i) block.add(xs[i]);
    merged.merge(block);
  }
  EXPECT_EQ(merged.count(), sequential.count());
  // Both are within a few rounding errors of the exact moments: 1e-13 relative.
  EXPECT_LT((merged.mean() - sequential.mean()).norm(), 1e-13 * sequential.mean().norm());
  EXPECT_LT((merged.covariance() - sequential.covariance()).norm(),
            1e-13 * sequential.covariance().norm());
}

TEST(RunningMoments, AnEmptySideMergesExactly) {
  RunningMoments<2> block;
  for (const auto& x : samples(10, 2)) block.add(x);
  RunningMoments<2> empty, into;
  into.merge(block);  // into an empty one: a copy
  EXPECT_EQ(into.mean(), block.mean());
  EXPECT_EQ(into.covariance(), block.covariance());
  into.merge(empty);  // an empty one into it: unchanged
  EXPECT_EQ(into.mean(), block.mean());
  EXPECT_EQ(into.covariance(), block.covariance());
  EXPECT_EQ(into.count(), 10);
}

TEST(RunningMoments, SavedAndLoadedExactly) {
  RunningMoments<3> m;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 20; ++i) m.add(Eigen::Vector3d(u(rng), u(rng), u(rng)));
  std::vector<double> flat;
  FlatWriter writer(flat);
  m.save(writer);
  EXPECT_EQ(flat.size(), 1u + 3u + 9u);
  RunningMoments<3> back;
  FlatReader reader(flat);
  back.load(reader);
  reader.finish();
  EXPECT_EQ(back.count(), m.count());
  EXPECT_EQ(back.mean(), m.mean());
  EXPECT_EQ(back.covariance(), m.covariance());
  FlatReader short_reader(std::span<const double>(flat).first(5));
  EXPECT_THROW(back.load(short_reader), std::runtime_error);
}

// The paper form's run (its general form, with the step view).
GeneralConfig paper_config() {
  RunConfig c = load_paper_config(std::string(BIASREG_SOURCE_DIR) + "/configs/paper.toml");
  c.trials = 90;
  c.steps = 12;
  c.block_trials = 16;  // 6 blocks per scenario, the last one short
  return general_form(c);
}

GeneralConfig general_config() {
  GeneralConfig c = load_run_config(std::string(BIASREG_SOURCE_DIR) + "/configs/atc.toml");
  c.trials = 7;
  c.block_trials = 2;
  return c;
}

std::vector<double> totals_of(const BlockedRun& run) {
  std::vector<double> t;
  run.save(t);
  return t;
}

// Bitwise, NaN equal to NaN: the totals as bytes.
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

// The totals with every timing value (seconds) zeroed.
template <class Run>
std::vector<double> untimed_totals(Run& run) {
  for (auto& r : run.results()) {
    r.seconds = 0.0;
    for (auto& e : r.estimators) e.seconds = 0.0;
  }
  return totals_of(run);
}

template <class Run, class Config>
void expect_resumed_equal(const Config& config) {
  Run whole(config, 1, nullptr);
  ASSERT_GT(whole.blocks(), 3u);
  ASSERT_EQ(execute(whole, {}), Outcome::complete);
  const std::vector<double> expected = untimed_totals(whole);

  for (std::size_t stop_after : {std::size_t{1}, whole.blocks() / 2, whole.blocks() - 1}) {
    Run first(config, 2, nullptr);
    std::vector<double> statistics;
    for (std::size_t b = 0; b < stop_after; ++b) {
      first.compute(b, statistics);
      first.merge(b, statistics);
    }
    Run second(config, 3, nullptr);  // another thread count
    second.restore(totals_of(first));
    for (std::size_t b = stop_after; b < second.blocks(); ++b) {
      second.compute(b, statistics);
      second.merge(b, statistics);
    }
    EXPECT_TRUE(same_bits(untimed_totals(second), expected)) << "after " << stop_after;
  }
  // The block statistics depend on nothing but the block: any order of
  // computing, one order of merging.
  Run reversed(config, 2, nullptr);
  std::vector<std::vector<double>> blocks(reversed.blocks());
  for (std::size_t b = reversed.blocks(); b-- > 0;) reversed.compute(b, blocks[b]);
  for (std::size_t b = 0; b < reversed.blocks(); ++b) reversed.merge(b, blocks[b]);
  EXPECT_TRUE(same_bits(untimed_totals(reversed), expected));
}

TEST(BlockedRun, PaperFormResumedFromAnyBlockEqualsUninterrupted) {
  expect_resumed_equal<GeneralRun>(paper_config());
}

TEST(BlockedRun, GeneralRunResumedFromAnyBlockEqualsUninterrupted) {
  expect_resumed_equal<GeneralRun>(general_config());
}

TEST(BlockedRun, SequenceOfRunsNumbersTheirBlocksInOrder) {
  GeneralConfig a = paper_config(), b = paper_config();
  b.trials = 20;  // 2 blocks per scenario
  GeneralRun ra(a, 1, nullptr), rb(b, 1, nullptr);
  RunSequence sequence({&ra, &rb});
  EXPECT_EQ(sequence.blocks(), ra.blocks() + rb.blocks());
  EXPECT_EQ(sequence.trials_in(ra.blocks() - 1), 90 - 5 * 16);
  EXPECT_EQ(sequence.trials_in(ra.blocks() + 1), 4);
  std::vector<double> totals = totals_of(sequence);
  totals.push_back(0.0);
  EXPECT_THROW(sequence.restore(totals), std::runtime_error);
}

TEST(BlockSize, FromTheConfigOnly) {
  EXPECT_EQ(trials_per_block(0, 1024, 100000, 16, 4096), 256);  // 256 KiB of records
  EXPECT_EQ(trials_per_block(0, 1 << 22, 100000, 16, 4096), 16);
  EXPECT_EQ(trials_per_block(0, 8, 100000, 16, 4096), 4096);
  EXPECT_EQ(trials_per_block(0, 256, 100, 16, 4096), 100);  // at most the run
  EXPECT_EQ(trials_per_block(7, 1024, 100, 16, 4096), 7);   // run.block_trials
}

class CheckpointFile : public ::testing::Test {
 protected:
  RunIdentity identity() const {
    return {"paper.toml", "[run]\ntrials = 90\n", config.trials, config.seed, 0, 0};
  }
  test::TempDir dir;
  GeneralConfig config = paper_config();
  std::string path = (dir.path() / "ck").string();
};

// The totals of the first `blocks` blocks of `run`, saved to `path`.
void save_blocks(GeneralRun& run, const std::string& path, const RunIdentity& identity,
                 std::size_t blocks) {
  Checkpoint checkpoint(path, identity, 1e9);
  checkpoint.resume(run);
  std::vector<double> statistics;
  for (std::size_t b = 0; b < blocks; ++b) {
    run.compute(b, statistics);
    run.merge(b, statistics);
  }
  checkpoint.save(run, blocks, false);  // not yet due: nothing written
  EXPECT_FALSE(std::filesystem::exists(path));
  checkpoint.save(run, blocks, true);
}

TEST_F(CheckpointFile, SavedAndResumed) {
  GeneralRun run(config, 1, nullptr);
  save_blocks(run, path, identity(), 4);
  GeneralRun back(config, 1, nullptr);
  Checkpoint again(path, identity(), 1e9);
  EXPECT_EQ(again.resume(back), 4u);
  EXPECT_TRUE(same_bits(totals_of(back), totals_of(run)));
  std::vector<std::string> left;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    left.push_back(entry.path().filename().string());
  }
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"ck", "ck.lock"}));  // no temporary file
}

// Links planted in the names the checkpoint writes beside FILE (another user
// in a shared folder): the save's temporary replaces the link, never writes
// through it, and a link as the lock is refused; their targets are untouched.
TEST_F(CheckpointFile, PlantedLinksAreNeverWrittenThrough) {
  const std::filesystem::path victim = dir.path() / "victim";
  { std::ofstream(victim) << "v"; }
  std::filesystem::permissions(victim, std::filesystem::perms::owner_read |
                                           std::filesystem::perms::owner_write);
  std::filesystem::create_symlink(victim, fmt::format("{}.partial-{}", path, ::getpid()));
  GeneralRun run(config, 1, nullptr);
  save_blocks(run, path, identity(), 2);
  EXPECT_EQ(test::read_file(victim), "v");
  EXPECT_TRUE(std::filesystem::is_regular_file(path));
  EXPECT_FALSE(std::filesystem::is_symlink(path));

  const std::string other = (dir.path() / "ck2").string();
  const std::filesystem::path target = dir.path() / "made-by-the-lock";
  std::filesystem::create_symlink(target, other + ".lock");
  EXPECT_THROW(Checkpoint(other, identity(), 1e9), InputError);
  EXPECT_FALSE(std::filesystem::exists(target));
}

TEST_F(CheckpointFile, ASecondUserAtOnceIsRefused) {
  Checkpoint first(path, identity(), 1e9);
  try {
    Checkpoint second(path, identity(), 1e9);
    ADD_FAILURE() << "two runs on one checkpoint";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another biasreg run is using"), std::string::npos)
        << e.what();
  }
}

TEST_F(CheckpointFile, AFolderOrAnUnwritablePlaceIsRefusedBeforeAnyWork) {
  std::filesystem::create_directory(dir.path() / "folder");
  EXPECT_THROW(Checkpoint((dir.path() / "folder").string(), identity(), 1e9), InputError);
  EXPECT_THROW(Checkpoint((dir.path() / "missing" / "ck").string(), identity(), 1e9), InputError);
}

TEST_F(CheckpointFile, AnotherRunsIsRefused) {
  GeneralRun run(config, 1, nullptr);
  save_blocks(run, path, identity(), 0);
  for (int change = 0; change < 3; ++change) {
    RunIdentity other = identity();
    if (change == 0) other.config_text += "# a comment\n";
    if (change == 1) other.seed += 1;
    if (change == 2) other.trials += 1;
    Checkpoint mismatched(path, other, 1e9);
    try {
      mismatched.resume(run);
      ADD_FAILURE() << "change " << change << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("another run"), std::string::npos) << e.what();
    }
  }
  GeneralConfig fewer_blocks = config;
  fewer_blocks.block_trials = 32;
  GeneralRun other_plan(fewer_blocks, 1, nullptr);
  Checkpoint planned(path, identity(), 1e9);
  EXPECT_THROW(planned.resume(other_plan), InputError);
}

TEST_F(CheckpointFile, ADamagedOneOrAnotherFileIsRefused) {
  GeneralRun run(config, 1, nullptr);
  save_blocks(run, path, identity(), 1);
  const std::string bytes = test::read_file(path);
  const auto refusal = [&](const std::string& content) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << content;
    try {
      Checkpoint(path, identity(), 1e9).resume(run);
      return std::string("accepted");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
  };
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;  // one bit of the statistics
  EXPECT_NE(refusal(flipped).find("checksum"), std::string::npos);
  EXPECT_NE(refusal(bytes.substr(0, bytes.size() - 100)).find("truncated"), std::string::npos);
  EXPECT_NE(refusal("biasreg checkpoint 1\n\n").find("no 'version'"), std::string::npos);
  // Not a checkpoint at all (a config given by mistake): never "remove it".
  const std::string other = refusal("[run]\ntrials = 5\n");
  EXPECT_NE(other.find("is not a biasreg checkpoint"), std::string::npos) << other;
  EXPECT_EQ(other.find("remove"), std::string::npos) << other;
}

}  // namespace
}  // namespace biasreg::app
