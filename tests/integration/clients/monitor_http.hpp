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

struct HttpReply {
  int status = 0;    // 0: no reply
  std::string body;  // of a server-sent event stream: up to the end of its first event
};

// One request to 127.0.0.1:port (Connection: close). An event stream is read up to its first
// event ("data: ...\n\n") and then closed.
inline HttpReply http_request(int port, const std::string& method, const std::string& path,
                              const std::string& form = "") {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return {};
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string response;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) {
    std::string request = method + " " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
    if (method == "POST")
      request +=
          "Content-Type: application/x-www-form-urlencoded\r\nContent-Length: " + std::to_string(form.size()) + "\r\n";
    request += "\r\n" + form;
    if (::send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size())) {
      char buf[8192];
      for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) {
        response.append(buf, static_cast<std::size_t>(n));
        const auto data = response.find("data: ");
        if (data != std::string::npos && response.find("\n\n", data) != std::string::npos) break;
      }
    }
  }
  ::close(fd);
  HttpReply reply;
  const auto body = response.find("\r\n\r\n");
  if (response.rfind("HTTP/1.1 ", 0) != 0 || body == std::string::npos) return reply;
  reply.status = std::stoi(response.substr(9, 3));
  reply.body = response.substr(body + 4);
  return reply;
}

// GET path from 127.0.0.1:port; the body ("" on any failure).
inline std::string http_get(int port, const std::string& path) { return http_request(port, "GET", path).body; }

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
