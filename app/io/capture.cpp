// DESIGN D4.
#include "app/io/capture.hpp"

#include <dlfcn.h>
#include <pcap/pcap.h>

#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>

#include "app/io/input_error.hpp"

namespace biasreg::app {

namespace {

// libpcap, loaded when the first capture is read: linked in, it and the
// libraries it needs (D-Bus, systemd, ...) would load at every start.
struct Pcap {
  decltype(&pcap_fopen_offline) fopen_offline = nullptr;
  decltype(&pcap_datalink) datalink = nullptr;
  decltype(&pcap_next_ex) next_ex = nullptr;
  decltype(&pcap_geterr) geterr = nullptr;
  decltype(&pcap_close) close = nullptr;
};

template <class F>
void bind(void* handle, const char* name, F& f) {
  f = reinterpret_cast<F>(::dlsym(handle, name));
  if (f == nullptr) throw std::runtime_error(std::string("libpcap lacks ") + name);
}

const Pcap& pcap() {
  static const Pcap api = [] {
    void* handle = nullptr;
    for (const char* name : {"libpcap.so.0.8", "libpcap.so.1", "libpcap.so"}) {
      if (handle == nullptr) handle = ::dlopen(name, RTLD_NOW | RTLD_LOCAL);
    }
    if (handle == nullptr) {
      throw std::runtime_error(
          "reading a pcap or pcapng capture needs libpcap (Debian: apt-get install libpcap0.8)");
    }
    Pcap p;
    bind(handle, "pcap_fopen_offline", p.fopen_offline);
    bind(handle, "pcap_datalink", p.datalink);
    bind(handle, "pcap_next_ex", p.next_ex);
    bind(handle, "pcap_geterr", p.geterr);
    bind(handle, "pcap_close", p.close);
    return p;  // the library stays loaded
  }();
  return api;
}

std::uint32_t big_endian(const std::uint8_t* p, int octets) {
  std::uint32_t v = 0;
  for (int k = 0; k < octets; ++k) v = (v << 8) | p[k];
  return v;
}

struct CloseCapture {
  void operator()(pcap_t* p) const { pcap().close(p); }
};

// The network layer of one packet: 4 (IPv4), 6 (IPv6) or 0 (something
// else), and where it starts.
struct Network {
  int version = 0;
  std::size_t at = 0;
};

Network network_layer(int link, std::span<const std::uint8_t> p) {
  const auto by_ether_type = [](std::uint32_t type, std::size_t at) {
    return Network{type == 0x0800 ? 4 : type == 0x86DD ? 6 : 0, at};
  };
  switch (link) {
    case DLT_EN10MB: {
      std::size_t at = 12;
      if (p.size() < at + 2) return {};
      std::uint32_t type = big_endian(&p[at], 2);
      while ((type == 0x8100 || type == 0x88A8 || type == 0x9100) && p.size() >= at + 6) {
        at += 4;  // a VLAN tag
        type = big_endian(&p[at], 2);
      }
      return by_ether_type(type, at + 2);
    }
    case DLT_LINUX_SLL:
      return p.size() < 16 ? Network{} : by_ether_type(big_endian(&p[14], 2), 16);
    case DLT_LINUX_SLL2:
      return p.size() < 20 ? Network{} : by_ether_type(big_endian(&p[0], 2), 20);
    case DLT_NULL:
    case DLT_LOOP: {
      if (p.size() < 4) return {};
      // The address family, in the capturing host's order (NULL) or big-endian (LOOP).
      const std::uint32_t be = big_endian(&p[0], 4);
      const std::uint32_t family = be > 0xFFFF ? __builtin_bswap32(be) : be;
      if (family == 2) return {4, 4};
      if (family == 24 || family == 28 || family == 30) return {6, 4};
      return {};
    }
    default: {  // raw IP: the version nibble says which
      if (p.empty()) return {};
      const int version = p[0] >> 4;
      return {version == 4 || version == 6 ? version : 0, 0};
    }
  }
}

// Counts a packet dropped.
bool dropped(long& count) {
  ++count;
  return false;
}

// An IPv4 header at `at`: moved past it, with the end of the datagram it
// frames; false (counted) when it holds no whole UDP datagram.
bool past_ipv4(std::span<const std::uint8_t> packet, bool cut, std::size_t& at,
               std::size_t& udp_end, CaptureCounts& counts) {
  if (packet.size() < at + 20) return dropped(cut ? counts.truncated : counts.other_packets);
  const std::size_t header_length = std::size_t{packet[at] & 0x0Fu} * 4;
  const std::uint32_t flags_offset = big_endian(&packet[at + 6], 2);
  if (packet[at + 9] != 17 || header_length < 20) return dropped(counts.other_packets);
  if ((flags_offset & 0x3FFFu) != 0) return dropped(counts.fragments);  // MF or an offset
  udp_end = at + big_endian(&packet[at + 2], 2);
  at += header_length;
  return true;
}

// The same for IPv6, past its extension headers.
bool past_ipv6(std::span<const std::uint8_t> packet, bool cut, std::size_t& at,
               std::size_t& udp_end, CaptureCounts& counts) {
  if (packet.size() < at + 40) return dropped(cut ? counts.truncated : counts.other_packets);
  int next = packet[at + 6];
  udp_end = at + 40 + big_endian(&packet[at + 4], 2);
  at += 40;
  // Hop-by-hop, routing and destination options before the UDP header.
  while ((next == 0 || next == 43 || next == 60) && packet.size() >= at + 2) {
    next = packet[at];
    at += (std::size_t{packet[at + 1]} + 1) * 8;
  }
  if (next == 44 && packet.size() >= at + 8) {
    // A fragment header; an atomic one (offset 0, no more) holds the whole datagram.
    if ((big_endian(&packet[at + 2], 2) & 0xFFF9u) != 0) return dropped(counts.fragments);
    next = packet[at];
    at += 8;
  }
  if (next != 17) return dropped(counts.other_packets);
  return true;
}

// A captured packet's UDP payload, or none (counted: another protocol, a
// fragment, a packet cut short).
std::optional<std::span<const std::uint8_t>> udp_payload(int link,
                                                         std::span<const std::uint8_t> packet,
                                                         bool cut, CaptureCounts& counts) {
  const Network network = network_layer(link, packet);
  std::size_t at = network.at, udp_end = 0;
  const bool udp = network.version == 4   ? past_ipv4(packet, cut, at, udp_end, counts)
                   : network.version == 6 ? past_ipv6(packet, cut, at, udp_end, counts)
                                          : dropped(counts.other_packets);
  if (!udp) return std::nullopt;
  if (packet.size() < at + 8) {
    dropped(cut ? counts.truncated : counts.other_packets);
    return std::nullopt;
  }
  const std::size_t end = at + big_endian(&packet[at + 4], 2);  // the UDP length
  if (big_endian(&packet[at + 4], 2) < 8 || end > udp_end) {
    dropped(counts.other_packets);
    return std::nullopt;
  }
  if (end > packet.size()) {
    dropped(counts.truncated);
    return std::nullopt;
  }
  return packet.subspan(at + 8, end - at - 8);
}

}  // namespace

bool is_capture(std::span<const std::uint8_t> head) {
  if (head.size() < 4) return false;
  const std::uint32_t magic = big_endian(head.data(), 4);
  return magic == 0xA1B2C3D4u || magic == 0xD4C3B2A1u || magic == 0xA1B23C4Du ||
         magic == 0x4D3CB2A1u || magic == 0x0A0D0D0Au;
}

void for_each_udp_datagram(const std::string& path, std::span<const std::uint8_t> file,
                           const std::function<void(std::span<const std::uint8_t>)>& datagram,
                           CaptureCounts& counts) {
  char error[PCAP_ERRBUF_SIZE] = {};
  // The bytes as a stream for libpcap, which closes it with the capture.
  std::FILE* stream =
      ::fmemopen(const_cast<std::uint8_t*>(file.data()), file.size(), "rb");
  if (stream == nullptr) throw InputError(path, 0, "", "cannot read the capture");
  const std::unique_ptr<pcap_t, CloseCapture> capture(pcap().fopen_offline(stream, error));
  if (!capture) {
    std::fclose(stream);
    throw InputError(path, 0, "", std::string("cannot read the capture: ") + error);
  }
  const int link = pcap().datalink(capture.get());
  if (link != DLT_NULL && link != DLT_EN10MB && link != DLT_RAW && link != DLT_LOOP &&
      link != DLT_LINUX_SLL && link != DLT_LINUX_SLL2 && link != DLT_IPV4 && link != DLT_IPV6) {
    throw InputError(path, 0, "",
                     "link layer " + std::to_string(link) +
                         " is not read (Ethernet, Linux cooked, raw IP or loopback are)");
  }
  pcap_pkthdr* header = nullptr;
  const std::uint8_t* bytes = nullptr;
  int status = 0;
  while ((status = pcap().next_ex(capture.get(), &header, &bytes)) == 1) {
    ++counts.packets;
    const std::span<const std::uint8_t> packet(bytes, header->caplen);
    const auto payload = udp_payload(link, packet, header->caplen < header->len, counts);
    if (!payload) continue;
    ++counts.udp_datagrams;
    datagram(*payload);
  }
  if (status == PCAP_ERROR) {
    const std::string message = pcap().geterr(capture.get());
    if (message.find("truncated") != std::string::npos) {  // the capture stopped mid-packet
      ++counts.truncated;
      return;
    }
    throw InputError(path, 0, "",
                     "damaged capture after packet " + std::to_string(counts.packets) + ": " +
                         message);
  }
}

}  // namespace biasreg::app
