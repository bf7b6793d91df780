// One name table per enum: the config loader, the writer, the validator, name() and the
// CLI's choices all read the same table, so a name exists in one place only.
//
// A module makes an enum reflectable by specialising EnumTable next to the enum:
//   template <> struct common::EnumTable<control::ControllerKind> {
//     static constexpr std::array<EnumEntry<control::ControllerKind>, 5> entries{{...}};
//   };
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace tcmpc::common {

template <class E>
struct EnumEntry {
  E value;
  const char* name;
};

/// Specialise with `static constexpr std::array<EnumEntry<E>, N> entries`.
template <class E>
struct EnumTable;

template <class E, class = void>
struct HasEnumTable : std::false_type {};
template <class E>
struct HasEnumTable<E, std::void_t<decltype(EnumTable<E>::entries)>> : std::true_type {};
template <class E>
inline constexpr bool kHasEnumTable = HasEnumTable<E>::value;

/// The name of a value ("" for a value outside the table, which a cast can make).
template <class E>
const char* enumName(E value) {
  for (const auto& e : EnumTable<E>::entries)
    if (e.value == value) return e.name;
  return "";
}

/// The value of a name; std::nullopt when the table has no such name.
template <class E>
std::optional<E> enumFromName(std::string_view name) {
  for (const auto& e : EnumTable<E>::entries)
    if (name == e.name) return e.value;
  return std::nullopt;
}

/// Every name, in table order (e.g. the CLI's allowed values).
template <class E>
std::vector<std::string> enumNames() {
  std::vector<std::string> out;
  for (const auto& e : EnumTable<E>::entries) out.emplace_back(e.name);
  return out;
}

/// "a, b, c" (messages) or with another separator ("a | b | c" for help texts).
template <class E>
std::string enumChoices(const char* separator = ", ") {
  std::string out;
  for (const auto& e : EnumTable<E>::entries) {
    if (!out.empty()) out += separator;
    out += e.name;
  }
  return out;
}

}  // namespace tcmpc::common
