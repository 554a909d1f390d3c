// The UDP datagrams of a pcap or pcapng capture (DESIGN D4), read with
// libpcap (loaded at the first capture): Ethernet (with VLAN tags), Linux cooked (SLL, SLL2), raw IP and
// BSD loopback link layers; IPv4 and IPv6.  Packets of other protocols,
// fragments (not reassembled) and packets cut short by the capture's snap
// length are counted and passed over.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>

namespace biasreg::app {

struct CaptureCounts {
  long packets = 0;
  long udp_datagrams = 0;
  long other_packets = 0;  ///< not UDP over IPv4 or IPv6
  long fragments = 0;      ///< IP fragments, not reassembled
  long truncated = 0;      ///< cut by the snap length before the datagram's end
};

/// Whether `head` (the first bytes of a file) starts a pcap or pcapng capture.
bool is_capture(std::span<const std::uint8_t> head);

/// Calls `datagram` with each UDP payload of the capture `bytes` (the file
/// `path`, read once: a pipe works too) in capture order.  Throws InputError
/// naming `path` when libpcap cannot open it, its link layer is not one of
/// the above, or the file is damaged after its header; std::runtime_error
/// when libpcap is not installed.
void for_each_udp_datagram(const std::string& path, std::span<const std::uint8_t> bytes,
                           const std::function<void(std::span<const std::uint8_t>)>& datagram,
                           CaptureCounts& counts);

}  // namespace biasreg::app
