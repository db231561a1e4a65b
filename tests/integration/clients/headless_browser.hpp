// Headless Chromium driven over the DevTools protocol on a pipe (--remote-debugging-pipe: the
// browser reads NUL-terminated JSON commands on fd 3 and writes replies and events on fd 4), for
// the tests of the operator page: one page, JavaScript evaluated in it, screenshots. Started by
// the test and ended by its PID (SIGTERM, then SIGKILL), and with the test when the test is
// killed (PR_SET_PDEATHSIG). Every host name but 127.0.0.1 resolves to nothing and background
// networking is off: the browser sends no traffic off the loopback interface.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <regex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "../../support/process.hpp"

namespace armpc::testing {

inline std::string base64_decoded(const std::string& in) {
  static const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  unsigned bits = 0;
  int count = 0;
  for (const char c : in) {
    const auto p = alphabet.find(c);
    if (p == std::string::npos) continue;  // padding, escapes
    bits = (bits << 6) | static_cast<unsigned>(p);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out += static_cast<char>((bits >> count) & 0xff);
    }
  }
  return out;
}

// The two pipes of the DevTools protocol, made before the browser starts (close-on-exec: only
// the copies the browser gets on fds 3 and 4 survive its exec).
struct DevToolsPipes {
  DevToolsPipes() {
    if (pipe2(to_browser, O_CLOEXEC) != 0 || pipe2(from_browser, O_CLOEXEC) != 0)
      throw std::runtime_error("pipe failed");
  }
  int to_browser[2] = {-1, -1}, from_browser[2] = {-1, -1};
};

class HeadlessBrowser {
 public:
  HeadlessBrowser(const std::string& chromium, const std::string& profile_dir, const std::string& log_path)
      : browser_(arguments(chromium, profile_dir), log_path, [this] {
          // Out of the way of 3 and 4 first, then onto them (dup2 clears close-on-exec).
          const int in = fcntl(pipes_.to_browser[0], F_DUPFD_CLOEXEC, 10);
          const int out = fcntl(pipes_.from_browser[1], F_DUPFD_CLOEXEC, 10);
          if (in < 0 || out < 0 || dup2(in, 3) != 3 || dup2(out, 4) != 4) _exit(125);
        }) {
    close(pipes_.to_browser[0]);
    close(pipes_.from_browser[1]);
    out_ = pipes_.to_browser[1];
    in_ = pipes_.from_browser[0];
  }
  // The pipes closed first (the browser sees its end of the protocol), then the browser ended
  // by its PID.
  ~HeadlessBrowser() {
    close(out_);
    close(in_);
    browser_.stop(std::chrono::seconds(5));
  }
  HeadlessBrowser(const HeadlessBrowser&) = delete;
  HeadlessBrowser& operator=(const HeadlessBrowser&) = delete;

  /// A DevTools command; its reply (the whole JSON message), or nothing within `timeout`.
  std::optional<std::string> call(const std::string& method, const std::string& params = "{}",
                                  std::chrono::milliseconds timeout = std::chrono::seconds(60)) {
    const int id = ++id_;
    const std::string msg = "{\"id\":" + std::to_string(id) + ",\"method\":\"" + method + "\",\"params\":" + params +
                            (session_.empty() ? "" : ",\"sessionId\":\"" + session_ + "\"") + "}";
    if (::write(out_, msg.c_str(), msg.size() + 1) != static_cast<ssize_t>(msg.size() + 1)) return std::nullopt;
    const std::string prefix = "{\"id\":" + std::to_string(id) + ",";
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      for (auto end = buffer_.find('\0'); end != std::string::npos; end = buffer_.find('\0')) {
        std::string reply = buffer_.substr(0, end);
        buffer_.erase(0, end + 1);
        if (reply.rfind(prefix, 0) == 0) return reply;
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{in_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return std::nullopt;
      char chunk[65536];
      const ssize_t n = ::read(in_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  /// Opens url in a new page of the given size and attaches to it; false when the browser did not.
  bool open(const std::string& url, int width, int height) {
    const auto target = call("Target.createTarget", "{\"url\":\"" + url + "\"}");
    std::smatch m;
    if (!target || !std::regex_search(*target, m, std::regex("\"targetId\":\"([^\"]+)\""))) return false;
    const auto attached =
        call("Target.attachToTarget", "{\"targetId\":\"" + std::string(m[1]) + "\",\"flatten\":true}");
    if (!attached || !std::regex_search(*attached, m, std::regex("\"sessionId\":\"([^\"]+)\""))) return false;
    session_ = m[1];
    return call("Emulation.setDeviceMetricsOverride", "{\"width\":" + std::to_string(width) +
                                                          ",\"height\":" + std::to_string(height) +
                                                          ",\"deviceScaleFactor\":1,\"mobile\":false}")
        .has_value();
  }

  /// The string value of a JavaScript expression in the page ("" when it has none).
  std::string evaluate(const std::string& expression) {
    std::string quoted;
    for (const char c : expression) quoted += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    const auto reply = call("Runtime.evaluate", "{\"expression\":\"String(" + quoted + ")\",\"returnByValue\":true}");
    std::smatch m;
    if (!reply || !std::regex_search(*reply, m, std::regex("\"value\":\"((?:[^\"\\\\]|\\\\.)*)\""))) return "";
    return m[1];
  }

  /// The page as PNG bytes ("" on failure).
  std::string screenshot() {
    const auto reply = call("Page.captureScreenshot", "{\"format\":\"png\"}");
    // Found by hand: a regular expression over a megabyte of base64 would recurse too deep.
    const std::string key = "\"data\":\"";
    const auto begin = reply ? reply->find(key) : std::string::npos;
    if (begin == std::string::npos) return "";
    const auto end = reply->find('"', begin + key.size());
    if (end == std::string::npos) return "";
    return base64_decoded(reply->substr(begin + key.size(), end - begin - key.size()));
  }

  pid_t pid() const { return browser_.pid(); }

 private:
  static std::vector<std::string> arguments(const std::string& chromium, const std::string& profile_dir) {
    return {chromium,
            "--headless",
            "--remote-debugging-pipe",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--no-default-browser-check",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-domain-reliability",
            "--disable-default-apps",
            "--disable-extensions",
            "--no-pings",
            "--disable-client-side-phishing-detection",
            "--hide-scrollbars",
            "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
            "--user-data-dir=" + profile_dir,
            "about:blank"};
  }

  DevToolsPipes pipes_;
  ChildProcess browser_;
  int out_ = -1, in_ = -1;
  int id_ = 0;
  std::string session_;
  std::string buffer_;
};

}  // namespace armpc::testing
