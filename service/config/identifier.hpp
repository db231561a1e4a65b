// Identifiers that cross the wire (loop ids, requester names). They reach file names
// (monitor-LOOP.png, per-loop CSVs), gnuplot, logs and the monitor's table, so they have one
// syntax, checked at every edge: the configuration files, the service's readers, the monitor,
// the supervisor and the plant. A string from the wire that fails it is refused, and shown
// only through escaped().
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace armpc::config {

/// The longest identifier the wire carries (the IDL's bounded string<63>).
inline constexpr std::size_t identifier_max_length = 63;

/// 1..63 characters of [A-Za-z0-9._-], the first a letter or a digit: no path separator, no
/// "." or "..", no quote, blank, comma, shell or gnuplot metacharacter, no control or non-ASCII
/// byte, and nothing a command line takes for an option.
bool is_identifier(std::string_view s) noexcept;

/// Why `s` is not an identifier ("loop_id ... must ..."), naming `what`; nullopt when it is one.
std::optional<std::string> identifier_problem(std::string_view s, std::string_view what);

/// `s` for a log line or a table: printable ASCII as it is, the backslash and every other byte
/// as \xNN (so two strings never look alike), cut after `max` bytes with "...". The result is
/// printable ASCII only.
std::string escaped(std::string_view s, std::size_t max = 80);

}  // namespace armpc::config
