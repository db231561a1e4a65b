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

/// A mirror's table spelled by the table of what it mirrors: `to` with entry at + i taking the
/// name of from[i], for an enum To numbered densely from 0 whose value at + i mirrors from[i]
/// (the wire's SolverPath and SolverStatus, from the solver's Stage and SolveStatus).
template <class To, std::size_t N, class From, std::size_t M>
constexpr std::array<EnumName<To>, N> mirrored_names(const std::array<EnumName<From>, M>& from,
                                                     std::array<EnumName<To>, N> to, std::size_t at) {
  for (std::size_t i = 0; i < M && at + i < N; ++i) to[at + i] = {static_cast<To>(at + i), from[i].name};
  return to;
}

}  // namespace armpc
