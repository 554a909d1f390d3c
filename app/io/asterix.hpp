// ASTERIX target reports (DESIGN D1-D3): CAT048 monoradar plots and CAT021
// ADS-B reports out of a stream of data blocks.
//
// A data block is CAT (1 byte), LEN (2 bytes, big-endian, the header
// included) and records; a record is its FSPEC (octets chained by their
// lowest bit, FX) and then the items its FSPEC names, in the category's UAP
// order.  Every item of the CAT048 (edition 1.2x) and CAT021 (edition 2.x)
// UAPs is skipped by its format when it is not used: fixed, extended
// (FX-chained), repetitive (a count octet), explicit (a length octet that
// counts itself, as RE and SP) and compound (its own FSPEC, then its
// sub-items).  A block of another category is skipped and counted; a block
// whose length or records do not hold (cut, an FRN the UAP lacks, an item
// past the block's end) is counted as damaged and skipped as a whole, and
// decoding goes on at the next block.  Nothing here throws on the data.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <utility>
#include <vector>

namespace biasreg::app::asterix {

/// One target report, each item empty when the record lacks it (or, for the
/// flight level, when it is marked invalid or garbled).
struct TargetReport {
  int category = 0;  ///< 48 or 21
  int sac = -1, sic = -1;  ///< I048/010, I021/010; -1 without it
  std::optional<double> time_of_day_s;        ///< I048/140; I021/071, else I021/073
  std::optional<std::uint32_t> aircraft_address;  ///< I048/220, I021/080
  std::optional<int> mode_3a;                 ///< I048/070, I021/070: the 12-bit code
  std::optional<int> track_number;            ///< I048/161, I021/161
  std::optional<double> flight_level;         ///< I048/090, I021/145 (FL, 1/4 LSB)
  std::optional<double> range_nm;             ///< I048/040 RHO
  std::optional<double> azimuth_deg;          ///< I048/040 THETA, clockwise from north
  std::optional<double> lat_deg, lon_deg;     ///< I021/131, else I021/130
  std::optional<double> geometric_height_ft;  ///< I021/140
  std::optional<int> nacp;                    ///< I021/090
  std::optional<double> measured_height_ft;   ///< I048/110 (a 3-D radar)
  int plot_type = -1;  ///< I048/020 TYP (0-7), -1 without it
  bool simulated = false, test = false;  ///< I048/020, I021/040 SIM and TST
};

/// What a stream held besides its reports.
struct DecodeCounts {
  std::map<int, long> records;  ///< per category, of every block read (48, 21)
  std::map<std::pair<int, int>, long> records_by_source;  ///< per (SAC, SIC), CAT048 and CAT021
  std::map<int, long> skipped_blocks;  ///< other categories, per category
  long damaged_blocks = 0;
  long dropped_simulated = 0, dropped_test = 0;  ///< SIM and TST reports, not in the output
  long trailing_bytes = 0;                       ///< after the last whole block
};

/// Whether `data` is whole data blocks: each LEN at least 3, the last
/// ending exactly at the end (how a UDP datagram of ASTERIX is told from
/// other traffic).
bool is_block_stream(std::span<const std::uint8_t> data);

/// Appends the reports of the data blocks in `data` (concatenated, as in a
/// raw recording or one UDP datagram) to `out`, SIM and TST ones counted
/// and left out.
void decode_blocks(std::span<const std::uint8_t> data, std::vector<TargetReport>& out,
                   DecodeCounts& counts);

/// The NACp (DESIGN D3) of the smallest 95 % horizontal bound EPU that holds
/// a fix of sigma `sigma_m` per axis (EPU >= 2.448 sigma): 11 for EPU < 3 m
/// down to 1 for EPU < 10 NM, 0 beyond.
int nacp_of_sigma(double sigma_m);
/// The sigma per axis a fix of `nacp` carries: its EPU bound / 2.448; empty
/// for 0 (unknown) or a value above 11.
std::optional<double> sigma_of_nacp(int nacp);

/// Writes target reports as data blocks, each value quantised to its item's
/// LSB (rounded to the nearest): a CAT048 plot as I048/010, /140, /020 (TYP
/// 5, a Mode S roll-call plot, with an address; else 1, a PSR plot), /040,
/// /090, /220 and /161 when it has them; a CAT021 report as I021/010, /040,
/// /161, /071, /131, /080, /140, /090 (NACp) and /145.  A block holds the
/// consecutive records of one category and one SAC/SIC, up to about 1 kB.
class BlockWriter {
 public:
  void add(const TargetReport& report);
  /// The blocks so far (the last one closed); the writer starts again empty.
  std::vector<std::uint8_t> finish();

 private:
  void close();
  std::vector<std::uint8_t> bytes_;
  std::size_t open_ = 0;  // where the open block starts
  bool has_open_ = false;
  int category_ = 0, sac_ = 0, sic_ = 0;
};

}  // namespace biasreg::app::asterix
