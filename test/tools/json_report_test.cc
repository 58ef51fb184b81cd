#include "tools/json_report.h"

#include <gtest/gtest.h>

#include <vector>

namespace rba {
namespace {

TEST(JsonReportTest, ArrayOfObjectsAndNull) {
  JsonReport first, second;
  first.Set("frames", 3);
  first.SetNull("joined_to");
  second.Set("name", "a\"b");
  JsonReport report;
  report.Set("segments", std::vector<JsonReport>{first, second});
  report.Set("none", std::vector<JsonReport>());
  EXPECT_EQ(report.ToString(),
            "{\n  \"segments\": [\n    {\"frames\": 3, \"joined_to\": null},\n"
            "    {\"name\": \"a\\\"b\"}\n  ],\n  \"none\": []\n}\n");
}

}  // namespace
}  // namespace rba
