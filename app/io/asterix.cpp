// DESIGN D1-D3.
#include "app/io/asterix.hpp"

#include <algorithm>
#include <array>
#include <cmath>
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

// The records of one block's body appended to `reports`; throws Damaged
// when one does not hold.
void decode_records(int category, std::span<const std::uint8_t> body,
                    std::vector<TargetReport>& reports) {
  const std::span<const Item> uap = category == 48 ? std::span<const Item>(kCat048)
                                                   : std::span<const Item>(kCat021);
  std::size_t at = 0;
  while (at < body.size()) {
    if (body[at] == 0) {  // an FSPEC of no items: padding when the rest is zeros too
      for (std::size_t k = at; k < body.size(); ++k) {
        if (body[k] != 0) throw Damaged{};
      }
      return;
    }
    const std::size_t fspec = chain_length(body, at);
    std::size_t next = at + fspec;
    static const TargetReport blank;  // copied: cheaper than the value-initialisation
    TargetReport& report = reports.emplace_back(blank);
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
    const std::size_t first = out.size();
    try {
      decode_records(category, body, out);
    } catch (const Damaged&) {
      out.resize(first);  // none of the block's records
      ++counts.damaged_blocks;
      continue;
    }
    counts.records[category] += static_cast<long>(out.size() - first);
    // Counted per run of one source (a block's records mostly share theirs);
    // SIM and TST reports dropped.
    std::size_t kept = first;
    for (std::size_t k = first; k < out.size();) {
      const int sac = out[k].sac, sic = out[k].sic;
      long run = 0;
      for (; k < out.size() && out[k].sac == sac && out[k].sic == sic; ++k, ++run) {
        if (out[k].simulated) {
          ++counts.dropped_simulated;
        } else if (out[k].test) {
          ++counts.dropped_test;
        } else {
          if (kept != k) out[kept] = out[k];
          ++kept;
        }
      }
      counts.records_by_source[{sac, sic}] += run;
    }
    out.resize(kept);
  }
}

// ------------------------------------------------------------------ writing

namespace {

// The EPU bounds of NACp 1-11 (m): 10, 4, 2, 1, 0.5, 0.3, 0.1, 0.05 NM, 30, 10, 3 m.
constexpr std::array<double, 12> kEpuBound = {0.0,   18520.0, 7408.0, 3704.0, 1852.0, 926.0,
                                              555.6, 185.2,   92.6,   30.0,   10.0,   3.0};
constexpr double kEpuPerSigma = 2.448;  // the 95 % radius of a circular normal, in sigmas

void put(std::vector<std::uint8_t>& out, std::uint64_t value, int octets) {
  for (int k = octets - 1; k >= 0; --k) out.push_back(static_cast<std::uint8_t>(value >> (8 * k)));
}

// round(value / lsb) in `bits` bits of two's complement, saturated.
std::uint64_t quantised(double value, double lsb, int bits) {
  const double top = std::ldexp(1.0, bits - 1) - 1.0;
  const double q = std::clamp(std::nearbyint(value / lsb), -top - 1.0, top);
  return static_cast<std::uint64_t>(static_cast<std::int64_t>(q)) & ((std::uint64_t{1} << bits) - 1);
}

// A time of day in 1/128 s, 24 bits, taken modulo a day.
std::uint64_t time_of_day(double seconds) {
  double t = std::fmod(seconds, 86400.0);
  if (t < 0.0) t += 86400.0;
  return static_cast<std::uint64_t>(std::nearbyint(t * 128.0)) % (std::uint64_t{86400} * 128u);
}

// The FSPEC of the UAP positions in `frns` (1-based, ascending).
void put_fspec(std::vector<std::uint8_t>& out, const std::vector<int>& frns) {
  int last = 0;
  for (int f : frns) last = std::max(last, (f - 1) / 7);
  const std::size_t at = out.size();
  out.resize(at + static_cast<std::size_t>(last) + 1, 0);
  for (int f : frns) {
    std::uint8_t& octet = out[at + static_cast<std::size_t>((f - 1) / 7)];
    octet = static_cast<std::uint8_t>(octet | (0x80u >> ((f - 1) % 7)));
  }
  for (int k = 0; k < last; ++k) {
    std::uint8_t& octet = out[at + static_cast<std::size_t>(k)];
    octet = static_cast<std::uint8_t>(octet | 1u);
  }
}

void put_cat048(std::vector<std::uint8_t>& out, const TargetReport& r) {
  std::vector<int> frns = {2, 3};
  if (r.sac >= 0) frns.insert(frns.begin(), 1);
  if (r.range_nm) frns.push_back(4);
  if (r.flight_level) frns.push_back(6);
  if (r.aircraft_address) frns.push_back(8);
  if (r.track_number) frns.push_back(11);
  put_fspec(out, frns);
  if (r.sac >= 0) {
    put(out, static_cast<std::uint64_t>(r.sac), 1);
    put(out, static_cast<std::uint64_t>(r.sic), 1);
  }
  put(out, time_of_day(r.time_of_day_s.value_or(0.0)), 3);
  put(out, static_cast<std::uint64_t>(r.aircraft_address ? 5 : 1) << 5, 1);
  if (r.range_nm) {
    const double rho = std::clamp(std::nearbyint(*r.range_nm * 256.0), 0.0, 65535.0);
    put(out, static_cast<std::uint64_t>(rho), 2);
    double theta = std::fmod(r.azimuth_deg.value_or(0.0), 360.0);
    if (theta < 0.0) theta += 360.0;
    put(out, static_cast<std::uint64_t>(std::nearbyint(theta * 65536.0 / 360.0)) % 65536u, 2);
  }
  if (r.flight_level) put(out, quantised(*r.flight_level, 0.25, 14), 2);  // V, G clear
  if (r.aircraft_address) put(out, *r.aircraft_address & 0xFFFFFFu, 3);
  if (r.track_number) put(out, static_cast<std::uint64_t>(*r.track_number) & 0x0FFFu, 2);
}

void put_cat021(std::vector<std::uint8_t>& out, const TargetReport& r) {
  std::vector<int> frns = {2};
  if (r.sac >= 0) frns.insert(frns.begin(), 1);
  if (r.track_number) frns.push_back(3);
  frns.push_back(5);
  if (r.lat_deg) frns.push_back(7);
  if (r.aircraft_address) frns.push_back(11);
  if (r.geometric_height_ft) frns.push_back(16);
  if (r.nacp) frns.push_back(17);
  if (r.flight_level) frns.push_back(21);
  put_fspec(out, frns);
  if (r.sac >= 0) {
    put(out, static_cast<std::uint64_t>(r.sac), 1);
    put(out, static_cast<std::uint64_t>(r.sic), 1);
  }
  put(out, 0, 1);  // I021/040: a 24-bit ICAO address, no extension
  if (r.track_number) put(out, static_cast<std::uint64_t>(*r.track_number) & 0x0FFFu, 2);
  put(out, time_of_day(r.time_of_day_s.value_or(0.0)), 3);
  if (r.lat_deg) {
    put(out, quantised(*r.lat_deg, 180.0 / 1073741824.0, 32), 4);
    const double lon = *r.lon_deg >= 180.0 ? *r.lon_deg - 360.0 : *r.lon_deg;  // [-180, 180)
    put(out, quantised(lon, 180.0 / 1073741824.0, 32), 4);
  }
  if (r.aircraft_address) put(out, *r.aircraft_address & 0xFFFFFFu, 3);
  if (r.geometric_height_ft) put(out, quantised(*r.geometric_height_ft, 6.25, 16), 2);
  if (r.nacp) {
    put(out, 1, 1);  // NUCr/NACv, NUCp/NIC 0, FX
    put(out, static_cast<std::uint64_t>(*r.nacp & 0x0F) << 1, 1);
  }
  if (r.flight_level) put(out, quantised(*r.flight_level, 0.25, 16), 2);
}

}  // namespace

int nacp_of_sigma(double sigma_m) {
  const double epu = kEpuPerSigma * sigma_m;
  for (int nacp = 11; nacp >= 1; --nacp) {
    if (epu < kEpuBound[static_cast<std::size_t>(nacp)]) return nacp;
  }
  return 0;
}

std::optional<double> sigma_of_nacp(int nacp) {
  if (nacp < 1 || nacp > 11) return std::nullopt;
  return kEpuBound[static_cast<std::size_t>(nacp)] / kEpuPerSigma;
}

void BlockWriter::close() {
  if (!has_open_) return;
  const std::size_t length = bytes_.size() - open_;
  bytes_[open_ + 1] = static_cast<std::uint8_t>(length >> 8);
  bytes_[open_ + 2] = static_cast<std::uint8_t>(length & 0xFF);
  has_open_ = false;
}

void BlockWriter::add(const TargetReport& report) {
  constexpr std::size_t kBlockSize = 1000;
  if (has_open_ && (report.category != category_ || report.sac != sac_ || report.sic != sic_ ||
                    bytes_.size() - open_ > kBlockSize)) {
    close();
  }
  if (!has_open_) {
    open_ = bytes_.size();
    bytes_.push_back(static_cast<std::uint8_t>(report.category));
    bytes_.push_back(0);
    bytes_.push_back(0);
    has_open_ = true;
    category_ = report.category;
    sac_ = report.sac;
    sic_ = report.sic;
  }
  if (report.category == 48) {
    put_cat048(bytes_, report);
  } else {
    put_cat021(bytes_, report);
  }
}

std::vector<std::uint8_t> BlockWriter::finish() {
  close();
  std::vector<std::uint8_t> out;
  out.swap(bytes_);
  return out;
}

}  // namespace biasreg::app::asterix
