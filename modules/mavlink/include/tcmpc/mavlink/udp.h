// UDP transport for the MAVLink link (docs/live.md): `udp://HOST:PORT` names the
// autopilot; one socket sends to it and receives its replies. The only module file that
// touches sockets; the codec and the session stay pure.
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace tcmpc::mavlink {

/// The autopilot link failed (cannot open or use the socket, the autopilot is silent or
/// refuses): the CLI exits 4 with what().
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An IPv4 UDP address.
struct UdpEndpoint {
  std::string host;  // dotted quad or a resolvable name, as given
  uint16_t port{0};
  sockaddr_in addr{};  // resolved
  std::string text() const { return "udp://" + host + ":" + std::to_string(port); }
  bool loopback() const;  // 127.0.0.0/8
};

/// Parses "udp://HOST:PORT" (PORT 1..65535; HOST resolved with getaddrinfo, IPv4).
/// @throws std::invalid_argument (a usage error, exit 2) naming the text and what is wrong.
UdpEndpoint parseUdpUrl(const std::string& url);

/// A non-blocking IPv4 UDP socket. Move-only; closes on destruction.
class UdpSocket {
 public:
  /// A socket that sends to `peer` (and hears anyone), from `local_port` (0: ephemeral;
  /// PX4 SITL's offboard link sends to 14540, as MAVROS expects).
  /// @throws LinkError when the socket cannot be created or the port bound.
  static UdpSocket toPeer(const UdpEndpoint& peer, uint16_t local_port = 0);
  /// A socket bound to `local` (a test peer or the simulated autopilot).
  /// @throws LinkError naming the address when it cannot be bound (in use, not local).
  static UdpSocket bound(const UdpEndpoint& local);

  UdpSocket(UdpSocket&& o) noexcept;
  UdpSocket& operator=(UdpSocket&& o) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  ~UdpSocket();

  /// Sends one datagram to the default peer (toPeer) or the last address heard from.
  /// @return false when the datagram could not be sent (no peer yet, or the kernel
  ///   refused: ECONNREFUSED from an earlier ICMP, ENOBUFS); errno-text in lastError().
  bool send(const uint8_t* data, std::size_t n);
  /// Sends to an explicit address.
  bool sendTo(const uint8_t* data, std::size_t n, const sockaddr_in& to);
  /// Waits up to timeout_ms (0: do not wait) for a datagram; returns its size (0: none).
  /// With `from`, stores the sender's address; send() then answers the last sender when
  /// the socket has no default peer.
  std::size_t receive(uint8_t* buf, std::size_t cap, int timeout_ms, sockaddr_in* from = nullptr);
  /// The local port (after bind or the first send).
  uint16_t localPort() const;
  const std::string& lastError() const { return error_; }

 private:
  explicit UdpSocket(int fd) : fd_(fd) {}
  int fd_{-1};
  bool have_peer_{false};
  bool answer_sender_{false};  // bound(): send() answers the last sender
  sockaddr_in peer_{};
  std::string error_;
};

}  // namespace tcmpc::mavlink
