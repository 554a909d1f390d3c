#include "app/io/observation_csv.hpp"

#include <array>
#include <limits>
#include <utility>
#include <vector>

#include "app/app_test_helpers.hpp"
#include "app/io/input_error.hpp"
#include "test_helpers.hpp"

namespace biasreg::app {
namespace {

const std::string kHeader = std::string(kObservationHeader) + "\n";

TEST(ObservationCsv, ReadsRowsAndToleratesCrLfAndBlankLines) {
  test::TempDir dir;
  const auto path =
      dir.write("ok.csv", kHeader + "0.0,3000.5,0.4,2990.0,500.0\r\n\n1.0,2999,-3.1,1,2\n");
  const auto rows = read_observations(path);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[0].range_m, 3000.5);
  EXPECT_DOUBLE_EQ(rows[1].bearing_rad, -3.1);
  EXPECT_DOUBLE_EQ(rows[1].gps_m.y(), 2.0);
}

struct BadCsv {
  const char* name;
  std::string body;
  long line;
  const char* field;
};

void PrintTo(const BadCsv& c, std::ostream* os) { *os << c.name; }

class ObservationCsvBad : public ::testing::TestWithParam<BadCsv> {};

TEST_P(ObservationCsvBad, NamesLineAndField) {
  test::TempDir dir;
  const auto path = dir.write("bad.csv", GetParam().body);
  try {
    read_observations(path);
    FAIL() << "no error for " << GetParam().name;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), GetParam().line) << e.what();
    EXPECT_EQ(e.field(), GetParam().field) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ObservationCsvBad,
    ::testing::Values(BadCsv{"wrong_header", "time,range,bearing,x,y\n0,1,2,3,4\n", 1, "header"},
                      BadCsv{"too_few_columns", kHeader + "0,3000,0.4,1\n", 2, "gps_y_m"},
                      BadCsv{"too_many_columns", kHeader + "0,3000,0.4,1,2\n1,3000,0.4,1,2,7\n", 3,
                             "row"},
                      BadCsv{"text", kHeader + "0,3000,north,1,2\n", 2, "bearing_rad"},
                      BadCsv{"nan", kHeader + "0,3000,0.4,nan,2\n", 2, "gps_x_m"},
                      BadCsv{"inf", kHeader + "0,inf,0.4,1,2\n", 2, "range_m"},
                      BadCsv{"empty_field", kHeader + "0,,0.4,1,2\n", 2, "range_m"},
                      BadCsv{"trailing_text", kHeader + "0,3000m,0.4,1,2\n", 2, "range_m"},
                      BadCsv{"negative_range", kHeader + "0,-5,0.4,1,2\n", 2, "range_m"},
                      BadCsv{"no_rows", kHeader, 1, ""}),
    [](const auto& test_info) { return std::string(test_info.param.name); });

// The Python module's arrays take the reader's checks without a file: the
// same rows, and the same refusals named by the source and line given.
TEST(ObservationRows, RowsFromMemoryAreTheFilesRows) {
  test::TempDir dir;
  const auto path = dir.write("ok.csv", kHeader + "0.0,3000.5,0.4,2990.0,500.0\n1.0,2999,-3.1,1,2\n");
  const auto from_file = read_observations(path);
  ObservationRows rows("arrays");
  rows.add(2, {0.0, 3000.5, 0.4, 2990.0, 500.0});
  rows.add(3, {1.0, 2999.0, -3.1, 1.0, 2.0});
  const auto from_memory = std::move(rows).finish(3);
  ASSERT_EQ(from_memory.size(), from_file.size());
  for (std::size_t k = 0; k < from_file.size(); ++k) {
    EXPECT_EQ(from_memory[k].time_s, from_file[k].time_s);
    EXPECT_EQ(from_memory[k].range_m, from_file[k].range_m);
    EXPECT_EQ(from_memory[k].bearing_rad, from_file[k].bearing_rad);
    EXPECT_EQ(from_memory[k].gps_m, from_file[k].gps_m);
  }
}

TEST(ObservationRows, RefusalsNameTheSourceLineAndField) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<std::array<double, 5>, const char*>> cases = {
      {{0.0, nan, 0.4, 1.0, 2.0}, "range_m"},      {{0.0, 3000.0, 0.4, 1.0, 1e300}, "gps_y_m"},
      {{0.0, -1.0, 0.4, 1.0, 2.0}, "range_m"},     {{0.0, 3000.0, 200.0, 1.0, 2.0}, "bearing_rad"},
      {{-1.0, 3000.0, 0.4, 1.0, 2.0}, "time_s"},  // after t = 0
  };
  for (const auto& [values, field] : cases) {
    ObservationRows rows("arrays");
    rows.add(2, {0.0, 3000.0, 0.4, 1.0, 2.0});
    try {
      rows.add(3, values);
      ADD_FAILURE() << "no error for field " << field;
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "arrays");
      EXPECT_EQ(e.line(), 3);
      EXPECT_EQ(e.field(), field) << e.what();
    }
  }
  EXPECT_THROW(ObservationRows("arrays").finish(1), InputError);  // no row
}

TEST(ObservationCsv, MissingFileIsAnInputError) {
  EXPECT_THROW(read_observations("/nonexistent/biasreg.csv"), InputError);
}

}  // namespace
}  // namespace biasreg::app
