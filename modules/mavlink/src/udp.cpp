#include "tcmpc/mavlink/udp.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace tcmpc::mavlink {
namespace {

std::string errnoText() { return std::strerror(errno); }

int makeSocket() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) throw LinkError("cannot create a UDP socket: " + errnoText());
  return fd;
}

}  // namespace

bool UdpEndpoint::loopback() const { return (ntohl(addr.sin_addr.s_addr) >> 24) == 127; }

UdpEndpoint parseUdpUrl(const std::string& url) {
  const std::string scheme = "udp://";
  const auto bad = [&](const std::string& why) {
    return std::invalid_argument(url + ": " + why + " (expected udp://HOST:PORT, e.g. " +
                                 "udp://127.0.0.1:14580 for PX4 SITL)");
  };
  if (url.compare(0, scheme.size(), scheme) != 0) throw bad("not a udp:// address");
  const std::string rest = url.substr(scheme.size());
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) throw bad("needs HOST:PORT");
  UdpEndpoint e;
  e.host = rest.substr(0, colon);
  // The link is IPv4 throughout (sockaddr_in); an IPv6 literal would otherwise be
  // reported as a name that "does not resolve".
  if (e.host.find_first_of("[]:") != std::string::npos)
    throw bad("host '" + e.host +
              "' is an IPv6 address: IPv6 addresses are not supported; use an IPv4 address "
              "or host name");
  const std::string port = rest.substr(colon + 1);
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
    throw bad("port '" + port + "' is not a number");
  const long p = std::stol(port);
  if (p < 1 || p > 65535) throw bad("port " + port + " is outside 1..65535");
  e.port = static_cast<uint16_t>(p);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int rc = ::getaddrinfo(e.host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || !res)
    throw bad("host '" + e.host + "' does not resolve (" + gai_strerror(rc) + ")");
  std::memcpy(&e.addr, res->ai_addr, sizeof(sockaddr_in));
  ::freeaddrinfo(res);
  e.addr.sin_port = htons(e.port);
  return e;
}

UdpSocket UdpSocket::toPeer(const UdpEndpoint& peer, uint16_t local_port) {
  UdpSocket s(makeSocket());
  if (local_port != 0) {
    sockaddr_in local{};
    local.sin_family = AF_INET;
    local.sin_addr.s_addr = htonl(INADDR_ANY);
    local.sin_port = htons(local_port);
    if (::bind(s.fd_, reinterpret_cast<const sockaddr*>(&local), sizeof(local)) != 0)
      throw LinkError("px4.local_port " + std::to_string(local_port) +
                      ": cannot listen there: " + errnoText());
  }
  s.have_peer_ = true;
  s.peer_ = peer.addr;
  return s;
}

UdpSocket UdpSocket::bound(const UdpEndpoint& local) {
  UdpSocket s(makeSocket());
  if (::bind(s.fd_, reinterpret_cast<const sockaddr*>(&local.addr), sizeof(local.addr)) != 0)
    throw LinkError(local.text() + ": cannot listen there: " + errnoText());
  s.answer_sender_ = true;
  return s;
}

UdpSocket::UdpSocket(UdpSocket&& o) noexcept
    : fd_(o.fd_),
      have_peer_(o.have_peer_),
      answer_sender_(o.answer_sender_),
      peer_(o.peer_),
      error_(std::move(o.error_)) {
  o.fd_ = -1;
}

UdpSocket& UdpSocket::operator=(UdpSocket&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_;
    have_peer_ = o.have_peer_;
    answer_sender_ = o.answer_sender_;
    peer_ = o.peer_;
    error_ = std::move(o.error_);
    o.fd_ = -1;
  }
  return *this;
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpSocket::send(const uint8_t* data, std::size_t n) {
  if (!have_peer_) {
    error_ = "no peer heard yet";
    return false;
  }
  return sendTo(data, n, peer_);
}

bool UdpSocket::sendTo(const uint8_t* data, std::size_t n, const sockaddr_in& to) {
  for (;;) {
    const ssize_t r = ::sendto(fd_, data, n, 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to));
    if (r == static_cast<ssize_t>(n)) return true;
    if (r < 0 && errno == EINTR) continue;
    error_ = r < 0 ? errnoText() : "short datagram";
    return false;
  }
}

std::size_t UdpSocket::receive(uint8_t* buf, std::size_t cap, int timeout_ms, sockaddr_in* from) {
  pollfd p{fd_, POLLIN, 0};
  int rc;
  do {
    rc = ::poll(&p, 1, timeout_ms);
  } while (rc < 0 && errno == EINTR);
  if (rc <= 0) return 0;
  sockaddr_in src{};
  socklen_t len = sizeof(src);
  ssize_t r;
  do {
    r = ::recvfrom(fd_, buf, cap, 0, reinterpret_cast<sockaddr*>(&src), &len);
  } while (r < 0 && errno == EINTR);
  // ECONNREFUSED (an ICMP port unreachable for an earlier send) and EAGAIN: no data.
  // (No error text: receive() runs on another thread than send().)
  if (r <= 0) return 0;
  if (from) *from = src;
  if (answer_sender_) {  // a bound socket answers whoever spoke last
    peer_ = src;
    have_peer_ = true;
  }
  return static_cast<std::size_t>(r);
}

uint16_t UdpSocket::localPort() const {
  sockaddr_in a{};
  socklen_t len = sizeof(a);
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) return 0;
  return ntohs(a.sin_port);
}

}  // namespace tcmpc::mavlink
