#include "tcmpc/common/params.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>

namespace tcmpc::common {
namespace {
enum class Color { kRed, kGreen };
}  // namespace
template <>
struct EnumTable<Color> {
  static constexpr std::array<EnumEntry<Color>, 2> entries{
      {{Color::kRed, "red"}, {Color::kGreen, "green"}}};
};
namespace {

struct Inner {
  int horizon{10};
  std::string mode{"a"};
  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"horizon", "steps", Rule::range(1, 100)}, s.horizon);
    v({"mode", "", Rule::oneOf({"a", "b"})}, s.mode);
  }
};
struct Outer {
  double dt{0.01};
  Eigen::Vector4d u_max{1, 1, 1, 1};
  Eigen::Vector4d u_min{-1, -1, -1, -1};
  Inner inner{};
  Color color{Color::kRed};
  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"dt", "s", Rule::gt(0)}, s.dt);
    v({"u_max", "m/s", Rule::any()}, s.u_max);
    v({"u_min", "m/s", Rule::any()}, s.u_min);
    v({"color", "", Rule::any()}, s.color);
    v.section("inner", s.inner);
    v.require((s.u_min.array() < s.u_max.array()).all(), "u_min",
              "must be below u_max element-wise");
  }
};

TEST(Validator, DefaultsAreValid) {
  Outer o;
  EXPECT_TRUE(validate(o).empty());
}

TEST(Validator, MessageNamesKeyValueAndRule) {
  Outer o;
  o.dt = -1;
  const auto errors = validate(o, "sim");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "sim.dt = -1: must be > 0");
}

TEST(Validator, NestedSectionsAndChoices) {
  Outer o;
  o.inner.horizon = 0;
  o.inner.mode = "zzz";
  const auto errors = validate(o, "mpc");
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "mpc.inner.horizon = 0: must be in [1, 100]");
  EXPECT_EQ(errors[1], "mpc.inner.mode = 'zzz': must be one of a, b");
}

TEST(Validator, CrossFieldRequireAndNonFinite) {
  Outer o;
  o.u_min[2] = 5;
  o.dt = std::nan("");
  const auto errors = validate(o);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "dt = nan: must be > 0");
  EXPECT_EQ(errors[1], "u_min: must be below u_max element-wise");
}

TEST(Validator, TakesConstSettings) {
  const Outer o;
  EXPECT_TRUE(validate(o).empty());
}

TEST(Validator, AnEnumValueOutsideItsTableIsReportedWithTheChoices) {
  Outer o;
  o.color = static_cast<Color>(7);
  const auto errors = validate(o);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "color = 7: must be one of red, green");
}

TEST(EnumNames, OneTableGivesNamesValuesAndChoices) {
  EXPECT_STREQ(enumName(Color::kGreen), "green");
  EXPECT_EQ(enumFromName<Color>("red"), Color::kRed);
  EXPECT_FALSE(enumFromName<Color>("blue").has_value());
  EXPECT_EQ(enumChoices<Color>(" | "), "red | green");
  EXPECT_EQ(enumNames<Color>(), (std::vector<std::string>{"red", "green"}));
}

TEST(Validator, NonFiniteValueOfAnAnyFieldSaysWhatIsWrong) {
  Outer o;
  o.u_max[1] = std::numeric_limits<double>::infinity();  // Rule::any() admits every finite value
  const auto errors = validate(o);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "u_max = [1, inf, 1, 1]: must be a finite number");
}

TEST(FormatValue, ShowsTheValueThatBreaksTheRuleNotARoundedOne) {
  EXPECT_EQ(formatValue(-1.0), "-1");
  EXPECT_EQ(formatValue(0.005), "0.005");
  EXPECT_EQ(formatValue(1e-300), "1e-300");
  EXPECT_EQ(formatValue(86400.0001), "86400.0001");  // 6 digits would print 86400
  EXPECT_EQ(formatValue(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(formatValue(std::nan("")), "nan");
  EXPECT_EQ(formatValue(-std::numeric_limits<double>::infinity()), "-inf");
  for (double v : {0.1, 1.0 / 30.0, 123456.789, 6.02214076e23, 5e-324})
    EXPECT_EQ(std::strtod(formatValue(v).c_str(), nullptr), v) << formatValue(v);
}

// A positive quantity with a ceiling: (lo, hi], lo itself and non-finite values out.
TEST(Rule, AboveUpToExcludesItsFloorAndKeepsItsCeiling) {
  const Rule r = Rule::aboveUpTo(0, 5);
  EXPECT_EQ(r.describe(), "must be in (0, 5]");
  EXPECT_TRUE(r.holds(5.0));
  EXPECT_TRUE(r.holds(1e-300));
  EXPECT_FALSE(r.holds(0.0));
  EXPECT_FALSE(r.holds(std::nextafter(5.0, 6.0)));
  EXPECT_FALSE(r.holds(std::nan("")));
}

}  // namespace
}  // namespace tcmpc::common
