// One name table per enum: its to_string and its parsing read the same table, so every value
// has exactly one spelling (in files, on the command line and in reports).
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace armpc {

template <class E>
struct EnumName {
  E value;
  const char* name;
};

/// The name of value in table; `unknown` for a value the table lacks (a cast from a number).
template <class E, std::size_t N>
constexpr const char* name_in(const std::array<EnumName<E>, N>& table, E value, const char* unknown) {
  for (const EnumName<E>& entry : table)
    if (entry.value == value) return entry.name;
  return unknown;
}

/// The value spelled `text` in table; nullopt for any other text.
template <class E, std::size_t N>
std::optional<E> parse_name(const std::array<EnumName<E>, N>& table, std::string_view text) {
  for (const EnumName<E>& entry : table)
    if (text == entry.name) return entry.value;
  return std::nullopt;
}

/// Every name of table in order (the choices an error message or a parser lists).
template <class E, std::size_t N>
std::vector<std::string> names_of(const std::array<EnumName<E>, N>& table) {
  std::vector<std::string> names;
  names.reserve(N);
  for (const EnumName<E>& entry : table) names.emplace_back(entry.name);
  return names;
}

}  // namespace armpc
