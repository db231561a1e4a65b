// The tests' side of `armpc-monitor serve`: a plain HTTP/1.1 GET over loopback, and the port a
// monitor started with --listen 127.0.0.1:0 printed.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <regex>
#include <string>

#include "runtime_test_support.hpp"

namespace armpc::testing {

// GET path from 127.0.0.1:port; the body ("" on any failure).
inline std::string http_get(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string response;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) {
    const std::string request = "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    if (::send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size())) {
      char buf[8192];
      for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) response.append(buf, static_cast<std::size_t>(n));
    }
  }
  ::close(fd);
  const auto body = response.find("\r\n\r\n");
  return body == std::string::npos ? "" : response.substr(body + 4);
}

// The port `armpc-monitor serve --listen 127.0.0.1:0` printed, or 0 when it did not within 20 s.
inline int served_port(const ChildProcess& monitor) {
  int port = 0;
  eventually([&] {
    std::smatch m;
    const std::string log = monitor.log();
    if (!std::regex_search(log, m, std::regex(R"(serving http://127\.0\.0\.1:(\d+)/)"))) return false;
    port = std::stoi(m[1]);
    return true;
  });
  return port;
}

}  // namespace armpc::testing
