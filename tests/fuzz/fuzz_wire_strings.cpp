// libFuzzer target: the strings that cross the wire into a file name, a script, a log or a page
// (loop ids in Measurement, Setpoint, Tuning, Status and Move; the Tuning's requester name).
// Every edge decides with config::is_identifier and shows a refused string only through
// config::escaped; armpc-monitor plot takes loop ids from a recording through
// monitor::rows_by_loop and names the PNG with monitor::plot_file. The input is used whole as
// one string and, split at '\n', as a recording. Checked against an independent statement of
// the syntax written here:
//   - is_identifier(s) exactly when s matches [A-Za-z0-9][A-Za-z0-9._-]{0,62} (std::regex);
//   - identifier_problem(s, ...) is empty exactly then, and otherwise printable ASCII;
//   - escaped(s) is printable ASCII and decodes back to s (no two strings look alike);
//   - an identifier's PNG is a direct child of the plot directory, an absolute path, and its
//     name is "monitor-" + s + ".png";
//   - every loop rows_by_loop returns is an identifier and is the second cell of each of its rows,
//     kept plus refused rows are at most the recording's lines, and each refusal it reports is
//     printable ASCII (the id in it escaped).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <sstream>
#include <string>

#include "config/identifier.hpp"
#include "recording.hpp"

namespace {

using namespace armpc;

void require(bool ok) {
  if (!ok) std::abort();
}

bool printable_ascii(const std::string& s) {
  for (char c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) return false;
  return true;
}

// Inverse of escaped() for an untruncated result: \xNN back to its byte.
std::string unescape(const std::string& e) {
  std::string out;
  for (std::size_t i = 0; i < e.size(); ++i) {
    if (e[i] == '\\') {
      require(i + 3 < e.size() && e[i + 1] == 'x');
      out += static_cast<char>(std::stoi(e.substr(i + 2, 2), nullptr, 16));
      i += 3;
    } else {
      out += e[i];
    }
  }
  return out;
}

void check_string(const std::string& s) {
  static const std::regex syntax("[A-Za-z0-9][A-Za-z0-9._-]{0,62}");
  const bool valid = config::is_identifier(s);
  require(valid == std::regex_match(s, syntax));
  const auto problem = config::identifier_problem(s, "loop id");
  require(problem.has_value() != valid);
  if (problem) require(printable_ascii(*problem));
  const std::string e = config::escaped(s, s.size());
  require(printable_ascii(e));
  require(unescape(e) == s);
  if (valid) {
    const std::filesystem::path dir = "/tmp/armpc-plots";
    const std::filesystem::path png = monitor::plot_file(dir, s);
    require(png.is_absolute());
    require(png.parent_path() == dir);
    require(png.filename().string() == "monitor-" + s + ".png");
  }
}

void check_recording(const std::string& text) {
  std::istringstream in(text);
  std::ostringstream errors;
  long refused = 0;
  const auto rows = monitor::rows_by_loop(in, "fuzz.csv", errors, refused);
  std::istringstream reported(errors.str());
  for (std::string line; std::getline(reported, line);) require(printable_ascii(line));  // refused ids only escaped
  long lines = 0, kept = 0;
  for (char c : text) lines += c == '\n';
  for (const auto& [loop, data] : rows) {
    require(config::is_identifier(loop));
    std::istringstream rs(data);
    for (std::string row; std::getline(rs, row); ++kept) {
      const auto a = row.find(',');
      require(a != std::string::npos && row.compare(a + 1, loop.size() + 1, loop + ",") == 0);
    }
  }
  require(kept + refused <= lines + 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string s(reinterpret_cast<const char*>(data), size);
  check_string(s);
  check_recording(s);
  return 0;
}
