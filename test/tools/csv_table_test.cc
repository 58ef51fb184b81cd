#include "tools/csv_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

class CsvTableTest : public test::TempDirTest {
 protected:
  std::string Write(const std::string& name, const std::string& contents) {
    return WriteText(name, contents);
  }
};

TEST_F(CsvTableTest, ReadsColumnsByName) {
  CsvTable table;
  std::string error;
  ASSERT_TRUE(ReadCsvTable(
      Write("a.csv", "keyframes, local_ms,gap\n2,1.5,\n3,2.5,nan\n\n4,1e3,7\n"), &table, &error))
      << error;
  ASSERT_EQ(table.rows(), 3u);
  EXPECT_EQ(table.Find("local_ms"), 1);
  EXPECT_EQ(table.Find("missing"), -1);
  EXPECT_EQ(table.columns[1][2], 1000.0);
  EXPECT_TRUE(std::isnan(table.columns[2][0]));
  EXPECT_TRUE(std::isnan(table.columns[2][1]));
  EXPECT_EQ(table.columns[2][2], 7.0);
}

TEST_F(CsvTableTest, BadInputNamesTheFileAndLine) {
  CsvTable table;
  std::string error;
  const std::string short_row = Write("b.csv", "x,y\n1,2\n3\n");
  EXPECT_FALSE(ReadCsvTable(short_row, &table, &error));
  EXPECT_EQ(error, short_row + ":3: 1 fields, the header has 2");
  const std::string word = Write("c.csv", "x,y\n1,two\n");
  EXPECT_FALSE(ReadCsvTable(word, &table, &error));
  EXPECT_EQ(error, word + ":2: column y: not a number: 'two'");
  const std::string duplicate = Write("d.csv", "x,x\n");
  EXPECT_FALSE(ReadCsvTable(duplicate, &table, &error));
  EXPECT_EQ(error, duplicate + ":1: duplicate column 'x'");
  const std::string empty = Write("e.csv", "\n");
  EXPECT_FALSE(ReadCsvTable(empty, &table, &error));
  EXPECT_EQ(error, empty + ": no header line");
  EXPECT_FALSE(ReadCsvTable(TempPath("missing.csv"), &table, &error));
  EXPECT_NE(error.find("missing.csv"), std::string::npos);
}

}  // namespace
}  // namespace rba
