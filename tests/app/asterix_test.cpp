// DESIGN D1-D3: hand-built ASTERIX records, laid out as the EUROCONTROL
// category specifications give them, decoded item by item; every item
// format skipped; damaged and foreign blocks counted and passed over.
#include "app/io/asterix.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <sstream>
#include <vector>

#include "app/app_test_helpers.hpp"
#include "app/cli/decode_command.hpp"
#include "test_helpers.hpp"

namespace biasreg::app::asterix {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes operator+(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The FSPEC naming `frns` (1-based), its FX bits set up to the last octet used.
Bytes fspec(std::initializer_list<int> frns) {
  int last = 0;
  for (int f : frns) last = std::max(last, (f - 1) / 7);
  Bytes octets(static_cast<std::size_t>(last + 1), 0);
  for (int f : frns) {
    std::uint8_t& octet = octets[static_cast<std::size_t>((f - 1) / 7)];
    octet = static_cast<std::uint8_t>(octet | (0x80u >> ((f - 1) % 7)));
  }
  for (int k = 0; k < last; ++k) {
    std::uint8_t& octet = octets[static_cast<std::size_t>(k)];
    octet = static_cast<std::uint8_t>(octet | 1u);
  }
  return octets;
}

// A data block: CAT, LEN (the header included), the records.
Bytes block(int category, const Bytes& records) {
  const std::size_t length = records.size() + 3;
  return Bytes{static_cast<std::uint8_t>(category), static_cast<std::uint8_t>(length >> 8),
               static_cast<std::uint8_t>(length & 0xFF)} +
         records;
}

struct Decoded {
  std::vector<TargetReport> reports;
  DecodeCounts counts;
};

Decoded decode(const Bytes& data) {
  Decoded d;
  decode_blocks(data, d.reports, d.counts);
  return d;
}

// One CAT048 plot with every item D2 uses: SAC/SIC 25/201, time of day
// 0x5A3C01 / 128 s, a Mode S roll-call plot (TYP 5), RHO 0x1234 / 256 NM and
// THETA 0x8001 x 360 / 2^16 deg, Mode 3/A 5033 (octal), FL 0x012C / 4, the
// address 4CA2F1, track 4095 and a 3-D height of -3 x 25 ft.
Bytes cat048_plot() {
  return fspec({1, 2, 3, 4, 5, 6, 8, 11, 19}) + Bytes{25, 201} + Bytes{0x5A, 0x3C, 0x01} +
         Bytes{0xA0} + Bytes{0x12, 0x34, 0x80, 0x01} + Bytes{0x0A, 0x1B} + Bytes{0x01, 0x2C} +
         Bytes{0x4C, 0xA2, 0xF1} + Bytes{0xFF, 0xFF} + Bytes{0x3F, 0xFD};
}

TEST(Asterix, Cat048PlotGivesEveryItemWithItsLsb) {
  const Decoded d = decode(block(48, cat048_plot()));
  ASSERT_EQ(d.reports.size(), 1u);
  const TargetReport& r = d.reports[0];
  EXPECT_EQ(r.category, 48);
  EXPECT_EQ(r.sac, 25);
  EXPECT_EQ(r.sic, 201);
  EXPECT_EQ(r.time_of_day_s, 0x5A3C01 / 128.0);
  EXPECT_EQ(r.plot_type, 5);
  EXPECT_EQ(r.range_nm, 0x1234 / 256.0);
  EXPECT_EQ(r.azimuth_deg, 0x8001 * 360.0 / 65536.0);
  EXPECT_EQ(r.mode_3a, 05033);
  EXPECT_EQ(r.flight_level, 75.0);
  EXPECT_EQ(r.aircraft_address, 0x4CA2F1u);
  EXPECT_EQ(r.track_number, 4095);  // the four spare bits above it ignored
  EXPECT_EQ(r.measured_height_ft, -75.0);
  EXPECT_FALSE(r.lat_deg.has_value());
  EXPECT_EQ(d.counts.records.at(48), 1);
  EXPECT_EQ(d.counts.damaged_blocks, 0);
}

// Negative flight levels are two's complement in 14 bits; V or G set means
// no flight level.
TEST(Asterix, Cat048FlightLevelSignAndValidity) {
  const auto level = [](std::uint8_t a, std::uint8_t b) {
    return decode(block(48, fspec({1, 6}) + Bytes{1, 2} + Bytes{a, b})).reports.at(0).flight_level;
  };
  EXPECT_EQ(level(0x3F, 0xFC), -1.0);
  EXPECT_EQ(level(0x00, 0x04), 1.0);
  EXPECT_FALSE(level(0x80, 0x04).has_value());  // V: not validated
  EXPECT_FALSE(level(0x40, 0x04).has_value());  // G: garbled
}

// Every format of the CAT048 UAP skipped between used items: the compound
// I048/130 (two subfields), the repetitive I048/250 (two MB registers), the
// extended I048/170 (two octets) and I048/030 (three), the compound I048/120
// (CAL and a repetitive RDS), SP and RE; the items after each come out
// right, and so does the next record.
TEST(Asterix, Cat048SkipsEveryItemFormat) {
  const Bytes record = fspec({1, 7, 10, 11, 14, 16, 19, 20, 27, 28}) + Bytes{7, 9} +
                       Bytes{0xA0, 0x11, 0x22} +                       // 130: SRL, SAM
                       Bytes{2} + Bytes(16, 0xEE) +                    // 250: 2 x 8
                       Bytes{0x01, 0x23} +                             // 161
                       Bytes{0x41, 0x00} +                             // 170: FX chain of 2
                       Bytes{0x03, 0x05, 0x08} +                       // 030: FX chain of 3
                       Bytes{0x00, 0x28} +                             // 110: 40 x 25 ft
                       Bytes{0xC0, 0x00, 0x10, 1} + Bytes(6, 0xDD) +   // 120: CAL, RDS x 1
                       Bytes{3, 0xAB, 0xCD} +                          // SP
                       Bytes{1};                                       // RE, empty
  const Decoded d = decode(block(48, record + cat048_plot()));
  ASSERT_EQ(d.counts.damaged_blocks, 0);
  ASSERT_EQ(d.reports.size(), 2u);
  EXPECT_EQ(d.reports[0].sac, 7);
  EXPECT_EQ(d.reports[0].track_number, 0x123);
  EXPECT_EQ(d.reports[0].measured_height_ft, 1000.0);
  EXPECT_EQ(d.reports[1].aircraft_address, 0x4CA2F1u);
}

// One CAT021 (edition 2.x) report with every item D3 uses, and skipped
// items of each format around them: I021/040 of two octets (SIM, TST
// clear), time of applicability 0x000100 / 128 s with a later time of
// reception that must not replace it, low- and high-resolution positions
// (the high one wins), geometric height -4 x 6.25 ft, quality with NACp 9,
// FL 350, the met compound, the trajectory-intent compound (an extended and
// a repetitive subfield), data ages with a two-octet FSPEC, and a reserved
// expansion field.
TEST(Asterix, Cat021ReportGivesEveryItemAndSkipsTheRest) {
  const Bytes record =
      fspec({1, 2, 3, 5, 6, 7, 11, 12, 16, 17, 19, 21, 31, 34, 37, 42, 48}) + Bytes{0x10, 0x20} +
      Bytes{0x01, 0x00} +                                   // 040
      Bytes{0x00, 0x2A} +                                   // 161
      Bytes{0x00, 0x01, 0x00} +                             // 071
      Bytes{0x20, 0x00, 0x00, 0xF0, 0x00, 0x00} +           // 130: 45 deg, -22.5 deg
      Bytes{0x10, 0x00, 0x00, 0x01, 0xFC, 0x00, 0x00, 0x00} +  // 131: 45 + 2^-30 x 180, -11.25
      Bytes{0x3C, 0x4D, 0x5E} +                             // 080
      Bytes{0x00, 0x02, 0x00} +                             // 073
      Bytes{0xFF, 0xFC} +                                   // 140
      Bytes{0x01, 0x13, 0x00} +                             // 090: NACp 9, a third octet
      Bytes{0x07, 0x77} +                                   // 070
      Bytes{0x05, 0x78} +                                   // 145: 1400 / 4
      Bytes{0xF0, 0, 1, 0, 2, 0, 3, 4} +                    // 220: all four
      Bytes{0xC0, 0x01, 0x00, 2} + Bytes(30, 0x77) +        // 110: TIS of 2, TID x 2
      Bytes{0x01, 0x00} +                                   // 271: two octets
      Bytes{0x81, 0x80, 9, 9} +                             // 295: ages 1 and 8
      Bytes{4, 0xDE, 0xAD, 0xBE};                           // RE
  const Decoded d = decode(block(21, record));
  ASSERT_EQ(d.counts.damaged_blocks, 0);
  ASSERT_EQ(d.reports.size(), 1u);
  const TargetReport& r = d.reports[0];
  EXPECT_EQ(r.category, 21);
  EXPECT_EQ(r.sac, 0x10);
  EXPECT_EQ(r.sic, 0x20);
  EXPECT_EQ(r.track_number, 42);
  EXPECT_EQ(r.time_of_day_s, 2.0);
  EXPECT_EQ(r.lat_deg, 45.0 + 180.0 / 1073741824.0);
  EXPECT_EQ(r.lon_deg, -11.25);
  EXPECT_EQ(r.aircraft_address, 0x3C4D5Eu);
  EXPECT_EQ(r.geometric_height_ft, -25.0);
  EXPECT_EQ(r.nacp, 9);
  EXPECT_EQ(r.mode_3a, 03567);
  EXPECT_EQ(r.flight_level, 350.0);
  EXPECT_FALSE(r.simulated || r.test);
}

// Without I021/131 the low-resolution position, without I021/071 the time
// of reception.
TEST(Asterix, Cat021FallsBackToLowResolutionAndReceptionTime) {
  const Bytes record = fspec({1, 6, 12}) + Bytes{1, 1} + Bytes{0xE0, 0x00, 0x00, 0x10, 0x00, 0x00} +
                       Bytes{0x00, 0x00, 0x81};
  const TargetReport r = decode(block(21, record)).reports.at(0);
  EXPECT_EQ(r.lat_deg, -45.0);
  EXPECT_EQ(r.lon_deg, 22.5);
  EXPECT_EQ(r.time_of_day_s, 129 / 128.0);
}

// SIM (I048/020's first octet, I021/040's second) and TST (the second
// octets) reports are counted and left out.
TEST(Asterix, SimulatedAndTestReportsAreDroppedAndCounted) {
  const Bytes sim48 = fspec({1, 3}) + Bytes{1, 1} + Bytes{0x30};
  const Bytes tst48 = fspec({1, 3}) + Bytes{1, 1} + Bytes{0x21, 0x80};
  const Bytes sim21 = fspec({1, 2}) + Bytes{2, 2} + Bytes{0x01, 0x20};
  const Bytes tst21 = fspec({1, 2}) + Bytes{2, 2} + Bytes{0x01, 0x10};
  const Decoded d = decode(block(48, sim48 + tst48 + cat048_plot()) + block(21, sim21 + tst21));
  ASSERT_EQ(d.reports.size(), 1u);
  EXPECT_EQ(d.counts.dropped_simulated, 2);
  EXPECT_EQ(d.counts.dropped_test, 2);
  EXPECT_EQ(d.counts.records.at(48), 3);
  EXPECT_EQ(d.counts.records.at(21), 2);
}

// A record cut mid-item, an FRN the UAP does not have, a repetitive count
// past the block: each block counted as damaged and skipped whole, the
// blocks around it decoded; a CAT034 block skipped and counted; a length
// past the end of the data ends the stream.
TEST(Asterix, DamagedAndForeignBlocksAreCountedAndSkipped) {
  const Bytes cut = fspec({1, 4}) + Bytes{1, 1} + Bytes{0x12, 0x34, 0x56};  // 040 short by one
  const Bytes frn43 = fspec({1, 43}) + Bytes{1, 1};
  const Bytes count = fspec({1, 10}) + Bytes{1, 1} + Bytes{9} + Bytes(8, 0);
  const Bytes data = block(48, cat048_plot()) + block(48, cut) + block(34, Bytes{0x80, 1, 2}) +
                     block(21, frn43) + block(48, count) + block(48, cat048_plot()) +
                     Bytes{48, 0x10, 0x00, 0xFD};
  const Decoded d = decode(data);
  EXPECT_EQ(d.reports.size(), 2u);
  EXPECT_EQ(d.counts.damaged_blocks, 4);
  EXPECT_EQ(d.counts.skipped_blocks.at(34), 1);
  EXPECT_EQ(d.counts.trailing_bytes, 4);
}

// `biasreg decode`: the pinned columns, empty cells for missing items, the
// address in six upper-case hex digits and Mode 3/A in four octal ones; the
// summary on stderr; a damaged capture or a missing file refused (exit 2,
// nothing written).
TEST(Asterix, DecodeCommandWritesTheReportsAsCsv) {
  test::TempDir dir;
  const Bytes plot21 = fspec({1, 6, 11, 12, 16, 17}) + Bytes{3, 4} +
                       Bytes{0x20, 0x00, 0x00, 0x10, 0x00, 0x00} + Bytes{0x00, 0x0A, 0xBC} +
                       Bytes{0x00, 0x00, 0x80} + Bytes{0x06, 0x40} + Bytes{0x01, 0x16};
  const Bytes data = block(48, cat048_plot()) + block(34, Bytes{0x80, 1, 2}) + block(21, plot21);
  const std::string path = dir.write("recording.ast", std::string(data.begin(), data.end()));
  const test::ProgramResult r = test::run_biasreg("decode '" + path + "' --out plots.csv", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(test::read_file(dir.path() / "plots.csv"),
            std::string(kDecodeHeader) + "\n" +
                "48,25,201,46200.0078125,4CA2F1,5033,4095,75,18.203125,180.0054931640625,,,,\n"
                "21,3,4,1,000ABC,,,,,,45,22.5,10000,11\n");
  EXPECT_NE(r.err.find("CAT034 blocks skipped 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("SAC/SIC 25/201: 1"), std::string::npos) << r.err;
  const std::string capture = dir.write("capture.pcap", std::string("\xD4\xC3\xB2\xA1", 4) + "xxxx");
  const test::ProgramResult refused = test::run_biasreg("decode '" + capture + "' --out c.csv", dir);
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("cannot read the capture"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "c.csv"));
  EXPECT_EQ(test::run_biasreg("decode missing.ast", dir).status, 2);
  // An empty file, a directory; --out empty, not a regular file, or the input itself.
  dir.write("empty.ast", "");
  EXPECT_EQ(test::run_biasreg("decode empty.ast", dir).status, 2);
  std::filesystem::create_directory(dir.path() / "folder");
  EXPECT_EQ(test::run_biasreg("decode folder", dir).status, 2);
  EXPECT_EQ(test::run_biasreg("decode '" + path + "' --out ''", dir).status, 2);
  EXPECT_EQ(test::run_biasreg("decode '" + path + "' --out folder", dir).status, 2);
  const test::ProgramResult itself = test::run_biasreg("decode '" + path + "' --out '" + path + "'", dir);
  EXPECT_EQ(itself.status, 2);
  EXPECT_NE(itself.err.find("also a recording"), std::string::npos) << itself.err;
  EXPECT_EQ(test::read_file(path), std::string(data.begin(), data.end()));
}

// Zero octets after a block's last record are padding, not records; a zero
// FSPEC with more after it is damage.
TEST(Asterix, ZeroFspecIsPaddingAtTheEndOnly) {
  const Decoded padded = decode(block(48, cat048_plot() + Bytes{0, 0, 0}));
  EXPECT_EQ(padded.reports.size(), 1u);
  EXPECT_EQ(padded.counts.damaged_blocks, 0);
  const Decoded inner = decode(block(48, cat048_plot() + Bytes{0} + cat048_plot()));
  EXPECT_EQ(inner.reports.size(), 0u);
  EXPECT_EQ(inner.counts.damaged_blocks, 1);
}

// A record without I048/010 has no SAC/SIC: its cells are empty, not 0/0.
TEST(Asterix, ARecordWithoutItsSourceLeavesItEmpty) {
  test::TempDir dir;
  const Bytes data = block(48, fspec({2, 4}) + Bytes{0, 0, 0x80} + Bytes{0x01, 0x00, 0x40, 0x00});
  const std::string path = dir.write("nosource.ast", std::string(data.begin(), data.end()));
  const test::ProgramResult r = test::run_biasreg("decode '" + path + "'", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, std::string(kDecodeHeader) + "\n48,,,1,,,,,1,90,,,,\n");
  EXPECT_NE(r.err.find("without SAC/SIC: 1"), std::string::npos) << r.err;
}

Bytes little_endian(std::uint32_t v, int octets) {
  Bytes b;
  for (int k = 0; k < octets; ++k) b.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
  return b;
}
Bytes big_endian16(std::size_t v) {
  return {static_cast<std::uint8_t>(v >> 8), static_cast<std::uint8_t>(v & 0xFF)};
}

// An IPv4 packet carrying a UDP datagram (port 8600), or its first fragment.
Bytes ipv4_udp(const Bytes& payload, bool fragment = false) {
  const Bytes udp = big_endian16(40000) + big_endian16(8600) + big_endian16(payload.size() + 8) +
                    Bytes{0, 0} + payload;
  return Bytes{0x45, 0} + big_endian16(udp.size() + 20) + Bytes{0, 1} +
         Bytes{static_cast<std::uint8_t>(fragment ? 0x20 : 0x40), 0} + Bytes{64, 17, 0, 0} +
         Bytes{10, 0, 0, 1, 239, 1, 2, 3} + udp;
}

// An Ethernet frame of `type` (with one VLAN tag when asked).
Bytes ethernet(std::size_t type, const Bytes& payload, bool vlan = false) {
  Bytes frame = Bytes(6, 0xFF) + Bytes{2, 0, 0, 0, 0, 1};
  if (vlan) frame = frame + big_endian16(0x8100) + big_endian16(42);
  return frame + big_endian16(type) + payload;
}

// A little-endian pcap file (microsecond stamps) of `link` frames.
Bytes pcap_file(int link, const std::vector<Bytes>& frames) {
  Bytes file = Bytes{0xD4, 0xC3, 0xB2, 0xA1} + little_endian(2, 2) + little_endian(4, 2) +
               little_endian(0, 4) + little_endian(0, 4) + little_endian(65535, 4) +
               little_endian(static_cast<std::uint32_t>(link), 4);
  std::uint32_t second = 1000;
  for (const Bytes& f : frames) {
    const auto n = static_cast<std::uint32_t>(f.size());
    file = file + little_endian(second++, 4) + little_endian(0, 4) + little_endian(n, 4) +
           little_endian(n, 4) + f;
  }
  return file;
}

// A pcapng file: section header, one Ethernet interface, enhanced packets.
Bytes pcapng_file(const std::vector<Bytes>& frames) {
  Bytes file = little_endian(0x0A0D0D0A, 4) + little_endian(28, 4) + little_endian(0x1A2B3C4D, 4) +
               little_endian(1, 2) + little_endian(0, 2) + Bytes(8, 0xFF) + little_endian(28, 4);
  file = file + little_endian(1, 4) + little_endian(20, 4) + little_endian(1, 2) +
         little_endian(0, 2) + little_endian(65535, 4) + little_endian(20, 4);
  for (const Bytes& f : frames) {
    Bytes data = f;
    while (data.size() % 4 != 0) data.push_back(0);
    const auto total = static_cast<std::uint32_t>(32 + data.size());
    file = file + little_endian(6, 4) + little_endian(total, 4) + little_endian(0, 4) +
           little_endian(0, 4) + little_endian(0, 4) +
           little_endian(static_cast<std::uint32_t>(f.size()), 4) +
           little_endian(static_cast<std::uint32_t>(f.size()), 4) + data + little_endian(total, 4);
  }
  return file;
}

// DESIGN D4: ASTERIX as UDP in a pcap among other traffic (an ARP frame, a
// UDP datagram that is not data blocks, an IP fragment), one datagram with
// a CAT034 block before its CAT048 one and one behind a VLAN tag; and in a
// pcapng.  Only the ASTERIX plots come out, everything else counted.
TEST(Asterix, DecodeReadsUdpFromPcapAndPcapng) {
  test::TempDir dir;
  const Bytes plot = block(48, cat048_plot());
  const Bytes capture = pcap_file(
      1, {ethernet(0x0806, Bytes(28, 0)), ethernet(0x0800, ipv4_udp(Bytes{0x12, 0x34, 0x01, 0x00})),
          ethernet(0x0800, ipv4_udp(block(34, Bytes{0x80, 1, 2}) + plot)),
          ethernet(0x0800, ipv4_udp(plot, true)), ethernet(0x0800, ipv4_udp(plot), true)});
  const std::string path = dir.write("capture.pcap", std::string(capture.begin(), capture.end()));
  const test::ProgramResult r = test::run_biasreg("decode '" + path + "' --out plots.csv", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string row = "48,25,201,46200.0078125,4CA2F1,5033,4095,75,18.203125,180.0054931640625,,,,\n";
  EXPECT_EQ(test::read_file(dir.path() / "plots.csv"), std::string(kDecodeHeader) + "\n" + row + row);
  EXPECT_NE(r.err.find("5 packets, 3 UDP datagrams (1 not ASTERIX), 1 other packets, 1 IP fragments"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("CAT034 blocks skipped 1"), std::string::npos) << r.err;
  const Bytes next = pcapng_file({ethernet(0x0800, ipv4_udp(plot))});
  const std::string ng = dir.write("capture.pcapng", std::string(next.begin(), next.end()));
  const test::ProgramResult g = test::run_biasreg("decode '" + ng + "'", dir);
  ASSERT_EQ(g.status, 0) << g.err;
  EXPECT_EQ(g.out, std::string(kDecodeHeader) + "\n" + row);
}

// `simulate --format asterix` writes the trial `simulate` writes as CSV: row
// by row the decoded recording holds each plot and fix within half an LSB
// of its item (slant range 1/256 NM, azimuth 360/2^16 deg, flight level
// 1/4, position 180/2^30 deg, geometric height 6.25 ft, time 1/128 s), at
// its sensor's SAC/SIC and, for SSR plots and fixes, its target's address
// as sensors.toml lists them.
TEST(Asterix, SimulatedRecordingIsTheTrialWithinAnLsb) {
  test::TempDir dir;
  const std::string config = test::config_path("croatia.toml");
  ASSERT_EQ(test::run_biasreg("simulate '" + config + "' --out csv", dir).status, 0);
  const test::ProgramResult a =
      test::run_biasreg("simulate '" + config + "' --out ast --format asterix", dir);
  ASSERT_EQ(a.status, 0) << a.err;
  ASSERT_EQ(test::run_biasreg("decode ast/recording.ast --out decoded.csv", dir).status, 0);
  const std::string sensors = test::read_file(dir.path() / "ast" / "sensors.toml");
  const auto listed = [&](const std::string& name, const std::string& key) {
    const std::size_t at = sensors.find(key, sensors.find("name = \"" + name + "\""));
    return sensors.substr(at, sensors.find('\n', at) - at);
  };
  std::istringstream csv(test::read_file(dir.path() / "csv" / "reports.csv"));
  std::istringstream decoded(test::read_file(dir.path() / "decoded.csv"));
  std::string row, plot;
  std::getline(csv, row);
  std::getline(decoded, plot);
  long rows = 0;
  while (std::getline(csv, row)) {
    ASSERT_TRUE(std::getline(decoded, plot)) << row;
    const std::vector<std::string> z = test::fields_of(row), d = test::fields_of(plot);
    ASSERT_EQ(d.size(), 14u) << plot;
    EXPECT_NEAR(std::stod(d[3]), std::stod(z[0]), 0.5 / 128.0) << row;
    EXPECT_EQ(listed(z[1], "sac_sic"), "sac_sic = [" + d[1] + ", " + d[2] + "]") << row;
    const bool radar = !z[3].empty();
    if (radar) {
      EXPECT_EQ(d[0], "48");
      EXPECT_NEAR(std::stod(d[8]) * 1852.0, std::stod(z[3]), 0.5 / 256.0 * 1852.0) << row;
      const double azimuth = std::remainder(std::stod(d[9]) - std::stod(z[4]), 360.0);
      EXPECT_LE(std::abs(azimuth), 0.5 * 360.0 / 65536.0) << row;
      ASSERT_FALSE(z[5].empty()) << row;  // croatia's radars are SSRs
      EXPECT_NEAR(std::stod(d[7]) * 100.0 * 0.3048, std::stod(z[5]), 0.125 * 100.0 * 0.3048) << row;
    } else {
      EXPECT_EQ(d[0], "21");
      EXPECT_NEAR(std::stod(d[10]), std::stod(z[6]), 0.5 * 180.0 / 1073741824.0) << row;
      EXPECT_NEAR(std::stod(d[11]), std::stod(z[7]), 0.5 * 180.0 / 1073741824.0) << row;
      EXPECT_NEAR(std::stod(d[12]) * 0.3048, std::stod(z[8]), 0.5 * 6.25 * 0.3048) << row;
      EXPECT_EQ(d[13], "8");  // sigma_m 15: a 95 % bound of 36.7 m, under NACp 8's 92.6 m
    }
    EXPECT_EQ(listed(z[2], "address"), "address = \"" + d[4] + "\"") << row;
    ++rows;
  }
  EXPECT_FALSE(std::getline(decoded, plot));
  EXPECT_EQ(rows, 4329);
}

// An aircraft at 70 km, above I048/090's FL 2047.75: `simulate --format
// asterix` refuses the trial (exit 2, nothing written) rather than saturate
// the flight level; the CSV form writes it.
TEST(Asterix, SimulateRefusesWhatAnItemCannotHold) {
  test::TempDir dir;
  std::string text = test::read_file(test::config_path("croatia.toml"));
  const std::string from = "height_m = 11280.0";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(), "height_m = 70000.0");
  const std::string path = dir.write("high.toml", text);
  const test::ProgramResult r =
      test::run_biasreg("simulate '" + path + "' --out ast --format asterix", dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("beyond I048/090's FL -2048 to 2047.75"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "ast"));
  EXPECT_EQ(test::run_biasreg("simulate '" + path + "' --out csv", dir).status, 0);
}

// D3's NACp table both ways: a sigma takes the smallest bound that holds its
// 95 % radius, and a NACp's sigma is its bound over 2.448.
TEST(Asterix, NacpAndSigma) {
  EXPECT_EQ(nacp_of_sigma(1.0), 11);   // 2.4 m < 3 m
  EXPECT_EQ(nacp_of_sigma(1.3), 10);   // 3.2 m
  EXPECT_EQ(nacp_of_sigma(15.0), 8);   // 36.7 m < 92.6 m
  EXPECT_EQ(nacp_of_sigma(37.9), 7);   // 92.8 m
  EXPECT_EQ(nacp_of_sigma(8000.0), 0);
  EXPECT_DOUBLE_EQ(*sigma_of_nacp(8), 92.6 / 2.448);
  EXPECT_DOUBLE_EQ(*sigma_of_nacp(1), 18520.0 / 2.448);
  EXPECT_FALSE(sigma_of_nacp(0).has_value());
  EXPECT_FALSE(sigma_of_nacp(12).has_value());
  for (int nacp = 1; nacp <= 11; ++nacp) EXPECT_EQ(nacp_of_sigma(*sigma_of_nacp(nacp) * 0.999), nacp);
}

}  // namespace
}  // namespace biasreg::app::asterix
