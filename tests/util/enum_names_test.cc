// ToName / FromName: one table gives both directions, and an unknown name's error lists the table.
#include "hdrslam/util/enum_names.h"

#include <gtest/gtest.h>

#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::ErrorOf;

enum class Fruit { kApple, kPear, kPlum };
constexpr EnumName<Fruit> kFruitNames[] = {{Fruit::kApple, "apple"}, {Fruit::kPear, "pear"}};

TEST(EnumNames, ToNameAndFromNameReadTheSameTable) {
  static_assert(ToName(Fruit::kPear, kFruitNames)[0] == 'p');  // usable in constant expressions
  for (const auto& [value, name] : kFruitNames) {
    EXPECT_STREQ(ToName(value, kFruitNames), name);
    EXPECT_EQ(FromName(name, kFruitNames, "fruit"), value);
  }
  EXPECT_STREQ(ToName(Fruit::kPlum, kFruitNames), "?");  // not in the table
  EXPECT_STREQ(ToName(Fruit::kPlum, kFruitNames, "unknown"), "unknown");
}

TEST(EnumNames, AnUnknownNameListsTheAcceptedOnes) {
  EXPECT_EQ(ErrorOf([] { FromName("fig", kFruitNames, "fruit"); }),
            "unknown fruit 'fig' (expected one of: apple, pear)");
  EXPECT_EQ(ErrorOf([] { FromName("Apple", kFruitNames, "fruit", {"choose ", " or "}); }),
            "unknown fruit 'Apple' (choose apple or pear)");
  EXPECT_EQ(ErrorOf([] { FromName("", kFruitNames, "fruit", {"", ", "}); }), "unknown fruit '' (apple, pear)");
}

}  // namespace
}  // namespace hdrslam
