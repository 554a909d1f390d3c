// DESIGN D1-D3.
#include "app/io/asterix.hpp"

#include <array>
#include <cstddef>

namespace biasreg::app::asterix {

namespace {

enum class Format : std::uint8_t { unused, fixed, extended, repetitive, explicit_length, compound };

// An item of a UAP (or a compound item's sub-item): its number in the
// category (10 for I048/010; 0 for RE, SP and sub-items) and how to find its
// length.  Extended: `size` octets, then one more while the last has FX.
// Repetitive: a count octet, then count x `size`.  Compound: its sub-FSPEC,
// then the sub-items it names among `subitems`.
struct Item {
  int number = 0;
  Format format = Format::unused;
  int size = 0;
  std::span<const Item> subitems = {};
};

constexpr Item fixed(int number, int size) { return {number, Format::fixed, size, {}}; }
constexpr Item extended(int number) { return {number, Format::extended, 1, {}}; }
constexpr Item repetitive(int number, int size) {
  return {number, Format::repetitive, size, {}};
}
constexpr Item explicit_length() { return {0, Format::explicit_length, 0, {}}; }
constexpr Item compound(int number, std::span<const Item> subitems) {
  return {number, Format::compound, 0, subitems};
}
constexpr Item unused() { return {}; }

// I048/130 radar plot characteristics: SRL, SRR, SAM, PRL, PAM, RPD, APD.
constexpr std::array<Item, 7> kPlotCharacteristics = {fixed(0, 1), fixed(0, 1), fixed(0, 1),
                                                      fixed(0, 1), fixed(0, 1), fixed(0, 1),
                                                      fixed(0, 1)};
// I048/120 radial Doppler speed: CAL, RDS.
constexpr std::array<Item, 2> kDopplerSpeed = {fixed(0, 2), repetitive(0, 6)};

constexpr std::array<Item, 28> kCat048 = {
    fixed(10, 2),   fixed(140, 3), extended(20),   fixed(40, 4),
    fixed(70, 2),   fixed(90, 2),  compound(130, kPlotCharacteristics),
    fixed(220, 3),  fixed(240, 6), repetitive(250, 8), fixed(161, 2),
    fixed(42, 4),   fixed(200, 4), extended(170),
    fixed(210, 4),  extended(30),  fixed(80, 2),   fixed(100, 4),
    fixed(110, 2),  compound(120, kDopplerSpeed),  fixed(230, 2),
    fixed(260, 7),  fixed(55, 1),  fixed(50, 2),   fixed(65, 1),
    fixed(60, 2),   explicit_length(),             explicit_length()};

// I021/220 met information: WS, WD, TMP, TRB.
constexpr std::array<Item, 4> kMetInformation = {fixed(0, 2), fixed(0, 2), fixed(0, 2),
                                                 fixed(0, 1)};
// I021/110 trajectory intent: TIS, TID.
constexpr std::array<Item, 2> kTrajectoryIntent = {extended(0), repetitive(0, 15)};
// I021/295 data ages: 23 ages of one octet each.
constexpr std::array<Item, 23> kDataAges = {
    fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1),
    fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1),
    fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1),
    fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1), fixed(0, 1)};

constexpr std::array<Item, 49> kCat021 = {
    fixed(10, 2),  extended(40),   fixed(161, 2),  fixed(15, 1),   fixed(71, 3),
    fixed(130, 6), fixed(131, 8),                                                  // FX
    fixed(72, 3),  fixed(150, 2),  fixed(151, 2),  fixed(80, 3),   fixed(73, 3),
    fixed(74, 4),  fixed(75, 3),                                                   // FX
    fixed(76, 4),  fixed(140, 2),  extended(90),   fixed(210, 1),  fixed(70, 2),
    fixed(230, 2), fixed(145, 2),                                                  // FX
    fixed(152, 2), fixed(200, 1),  fixed(155, 2),  fixed(157, 2),  fixed(160, 4),
    fixed(165, 2), fixed(77, 3),                                                   // FX
    fixed(170, 6), fixed(20, 1),   compound(220, kMetInformation), fixed(146, 2),
    fixed(148, 2), compound(110, kTrajectoryIntent), fixed(16, 1),               // FX
    fixed(8, 1),   extended(271),  fixed(132, 1),  repetitive(250, 8), fixed(260, 7),
    fixed(400, 1), compound(295, kDataAges),                                       // FX
    unused(),      unused(),       unused(),       unused(),       unused(),
    explicit_length(), explicit_length()};

// A record or block that does not hold: the block is skipped.
struct Damaged {};

// The octets of an FX chain starting at `at` (an FSPEC, or an extended item).
std::size_t chain_length(std::span<const std::uint8_t> data, std::size_t at) {
  std::size_t n = 0;
  do {
    if (at + n >= data.size()) throw Damaged{};
    ++n;
  } while ((data[at + n - 1] & 1u) != 0);
  return n;
}

// Whether the FSPEC of `n` octets at `at` names position `index` (0-based).
bool names(std::span<const std::uint8_t> data, std::size_t at, std::size_t n, std::size_t index) {
  const std::size_t octet = index / 7;
  return octet < n && (data[at + octet] & (0x80u >> (index % 7))) != 0;
}

std::size_t item_length(const Item& item, std::span<const std::uint8_t> data, std::size_t at);

// A compound item's length: its FSPEC, then each sub-item it names.
std::size_t compound_length(const Item& item, std::span<const std::uint8_t> data,
                            std::size_t at) {
  const std::size_t fspec = chain_length(data, at);
  std::size_t length = fspec;
  for (std::size_t index = 0; index < 7 * fspec; ++index) {
    if (!names(data, at, fspec, index)) continue;
    if (index >= item.subitems.size()) throw Damaged{};
    length += item_length(item.subitems[index], data, at + length);
  }
  return length;
}

// The length of `item` at `at`, checked against the end of `data`.
std::size_t item_length(const Item& item, std::span<const std::uint8_t> data, std::size_t at) {
  std::size_t length = 0;
  switch (item.format) {
    case Format::unused:
      throw Damaged{};
    case Format::fixed:
      length = static_cast<std::size_t>(item.size);
      break;
    case Format::extended:
      length = chain_length(data, at);
      break;
    case Format::repetitive:
      if (at >= data.size()) throw Damaged{};
      length = 1 + static_cast<std::size_t>(data[at]) * static_cast<std::size_t>(item.size);
      break;
    case Format::explicit_length:
      if (at >= data.size() || data[at] == 0) throw Damaged{};
      length = data[at];
      break;
    case Format::compound:
      length = compound_length(item, data, at);
      break;
  }
  if (at + length > data.size()) throw Damaged{};
  return length;
}

std::uint32_t unsigned_of(std::span<const std::uint8_t> d, std::size_t at, int octets) {
  std::uint32_t v = 0;
  for (int k = 0; k < octets; ++k) v = (v << 8) | d[at + static_cast<std::size_t>(k)];
  return v;
}

// The two's complement value of the low `bits` bits of v.
std::int64_t signed_of(std::uint32_t v, int bits) {
  const std::int64_t x = static_cast<std::int64_t>(v & ((std::uint64_t{1} << bits) - 1));
  return x >= (std::int64_t{1} << (bits - 1)) ? x - (std::int64_t{1} << bits) : x;
}

void decode_cat048(int number, std::span<const std::uint8_t> d, TargetReport& r) {
  switch (number) {
    case 10:
      r.sac = d[0];
      r.sic = d[1];
      break;
    case 140:
      r.time_of_day_s = unsigned_of(d, 0, 3) / 128.0;
      break;
    case 20:
      r.plot_type = d[0] >> 5;
      r.simulated = (d[0] & 0x10u) != 0;
      r.test = d.size() > 1 && (d[1] & 0x80u) != 0;
      break;
    case 40:
      r.range_nm = unsigned_of(d, 0, 2) / 256.0;
      r.azimuth_deg = unsigned_of(d, 2, 2) * (360.0 / 65536.0);
      break;
    case 70:
      r.mode_3a = static_cast<int>(unsigned_of(d, 0, 2) & 0x0FFFu);
      break;
    case 90:
      if ((d[0] & 0xC0u) == 0) {  // V and G clear
        r.flight_level = static_cast<double>(signed_of(unsigned_of(d, 0, 2), 14)) / 4.0;
      }
      break;
    case 220:
      r.aircraft_address = unsigned_of(d, 0, 3);
      break;
    case 161:
      r.track_number = static_cast<int>(unsigned_of(d, 0, 2) & 0x0FFFu);
      break;
    case 110:
      r.measured_height_ft = static_cast<double>(signed_of(unsigned_of(d, 0, 2), 14)) * 25.0;
      break;
    default:
      break;
  }
}

void decode_cat021(int number, std::span<const std::uint8_t> d, TargetReport& r) {
  switch (number) {
    case 10:
      r.sac = d[0];
      r.sic = d[1];
      break;
    case 40:  // ATP ARC RC RAB FX; DCR GBS SIM TST SAA CL FX; ...
      r.simulated = d.size() > 1 && (d[1] & 0x20u) != 0;
      r.test = d.size() > 1 && (d[1] & 0x10u) != 0;
      break;
    case 71:
      r.time_of_day_s = unsigned_of(d, 0, 3) / 128.0;
      break;
    case 73:
      if (!r.time_of_day_s) r.time_of_day_s = unsigned_of(d, 0, 3) / 128.0;
      break;
    case 130:
      if (!r.lat_deg) {
        r.lat_deg = static_cast<double>(signed_of(unsigned_of(d, 0, 3), 24)) * (180.0 / 8388608.0);
        r.lon_deg = static_cast<double>(signed_of(unsigned_of(d, 3, 3), 24)) * (180.0 / 8388608.0);
      }
      break;
    case 131:  // after I021/130 in the UAP: it wins
      r.lat_deg = static_cast<double>(signed_of(unsigned_of(d, 0, 4), 32)) * (180.0 / 1073741824.0);
      r.lon_deg = static_cast<double>(signed_of(unsigned_of(d, 4, 4), 32)) * (180.0 / 1073741824.0);
      break;
    case 140:
      r.geometric_height_ft = static_cast<double>(signed_of(unsigned_of(d, 0, 2), 16)) * 6.25;
      break;
    case 145:
      r.flight_level = static_cast<double>(signed_of(unsigned_of(d, 0, 2), 16)) / 4.0;
      break;
    case 80:
      r.aircraft_address = unsigned_of(d, 0, 3);
      break;
    case 90:  // NUCr/NACv NUCp/NIC FX; NICbaro SIL NACp FX; ...
      if (d.size() > 1) r.nacp = (d[1] >> 1) & 0x0F;
      break;
    case 161:
      r.track_number = static_cast<int>(unsigned_of(d, 0, 2) & 0x0FFFu);
      break;
    case 70:
      r.mode_3a = static_cast<int>(unsigned_of(d, 0, 2) & 0x0FFFu);
      break;
    default:
      break;
  }
}

// The records of one block's body; throws Damaged when one does not hold.
void decode_records(int category, std::span<const std::uint8_t> body,
                    std::vector<TargetReport>& reports) {
  const std::span<const Item> uap = category == 48 ? std::span<const Item>(kCat048)
                                                   : std::span<const Item>(kCat021);
  std::size_t at = 0;
  while (at < body.size()) {
    const std::size_t fspec = chain_length(body, at);
    std::size_t next = at + fspec;
    TargetReport report;
    report.category = category;
    for (std::size_t index = 0; index < 7 * fspec; ++index) {
      if (!names(body, at, fspec, index)) continue;
      if (index >= uap.size()) throw Damaged{};
      const Item& item = uap[index];
      const std::size_t length = item_length(item, body, next);
      const std::span<const std::uint8_t> value = body.subspan(next, length);
      if (category == 48) {
        decode_cat048(item.number, value, report);
      } else {
        decode_cat021(item.number, value, report);
      }
      next += length;
    }
    reports.push_back(report);
    at = next;
  }
}

}  // namespace

bool is_block_stream(std::span<const std::uint8_t> data) {
  std::size_t at = 0;
  while (data.size() - at >= 3) {
    const std::size_t length = unsigned_of(data, at + 1, 2);
    if (length < 3 || length > data.size() - at) return false;
    at += length;
  }
  return at == data.size() && !data.empty();
}

void decode_blocks(std::span<const std::uint8_t> data, std::vector<TargetReport>& out,
                   DecodeCounts& counts) {
  std::vector<TargetReport> block_reports;
  std::size_t at = 0;
  while (at < data.size()) {
    if (data.size() - at < 3) {
      counts.trailing_bytes += static_cast<long>(data.size() - at);
      return;
    }
    const int category = data[at];
    const std::size_t length = unsigned_of(data, at + 1, 2);
    if (length < 3 || length > data.size() - at) {
      // The length does not hold: nothing after it can be found again.
      ++counts.damaged_blocks;
      counts.trailing_bytes += static_cast<long>(data.size() - at);
      return;
    }
    const std::span<const std::uint8_t> body = data.subspan(at + 3, length - 3);
    at += length;
    if (category != 48 && category != 21) {
      ++counts.skipped_blocks[category];
      continue;
    }
    block_reports.clear();
    try {
      decode_records(category, body, block_reports);
    } catch (const Damaged&) {
      ++counts.damaged_blocks;
      continue;
    }
    for (const TargetReport& r : block_reports) {
      ++counts.records[category];
      ++counts.records_by_source[{r.sac, r.sic}];
      if (r.simulated) {
        ++counts.dropped_simulated;
      } else if (r.test) {
        ++counts.dropped_test;
      } else {
        out.push_back(r);
      }
    }
  }
}

}  // namespace biasreg::app::asterix
