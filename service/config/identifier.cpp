#include "config/identifier.hpp"

namespace armpc::config {

namespace {

constexpr bool alnum(char c) noexcept {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}
constexpr bool identifier_char(char c) noexcept { return alnum(c) || c == '.' || c == '_' || c == '-'; }

}  // namespace

bool is_identifier(std::string_view s) noexcept {
  if (s.empty() || s.size() > identifier_max_length || !alnum(s.front())) return false;
  for (char c : s)
    if (!identifier_char(c)) return false;
  return true;
}

std::optional<std::string> identifier_problem(std::string_view s, std::string_view what) {
  if (is_identifier(s)) return std::nullopt;
  std::string why = std::string(what) + " \"" + escaped(s) + "\" ";
  if (s.empty()) return why + "is empty";
  if (s.size() > identifier_max_length)
    return why + "has " + std::to_string(s.size()) + " characters, the wire carries at most " +
           std::to_string(identifier_max_length);
  if (!alnum(s.front())) return why + "must start with a letter or a digit";
  return why + "may contain only letters, digits, '.', '_' and '-'";
}

std::string escaped(std::string_view s, std::size_t max) {
  static constexpr char hex[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < max; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\') {
      out += static_cast<char>(c);
    } else {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 0xf];
    }
  }
  if (s.size() > max) out += "...";
  return out;
}

}  // namespace armpc::config
