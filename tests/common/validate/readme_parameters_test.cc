// The README's parameter table (section "Parameters") is the user's view of
// kParameters: every row is checked against ParameterSpecs() — the same
// names, and per name unit, range, whether SET_PARAMETER may change it (and
// where it is set otherwise) and the meaning. Also: how SET_PARAMETER
// rejections of non-runtime and out-of-range values read.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "common/validate/validate.h"

namespace kwsim {
namespace {

constexpr const char* kReadme = KWSIM_SOURCE_DIR "/README.md";
const std::vector<std::string> kHeader = {"parameter", "unit", "min", "max", "runtime", "meaning"};
constexpr const char* kNoUnit = "—";  // the table's mark for a dimensionless parameter

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string StripBackticks(std::string s) {
  std::string out;
  for (char c : s)
    if (c != '`') out += c;
  return out;
}

// "| a | b |" -> {"a", "b"}.
std::vector<std::string> Cells(const std::string& line) {
  std::string s = Trim(line);
  if (!s.empty() && s.front() == '|') s.erase(0, 1);
  if (!s.empty() && s.back() == '|') s.pop_back();
  std::vector<std::string> cells;
  std::stringstream in(s);
  std::string cell;
  while (std::getline(in, cell, '|')) cells.push_back(Trim(cell));
  if (!s.empty() && s.back() == '|') cells.push_back("");
  return cells;
}

// A markdown heading's level (0: not a heading) and text.
int HeadingLevel(const std::string& line, std::string* text) {
  size_t n = 0;
  while (n < line.size() && line[n] == '#') ++n;
  if (n == 0 || n >= line.size() || line[n] != ' ') return 0;
  *text = Trim(line.substr(n));
  return static_cast<int>(n);
}

struct Row {
  int line = 0;
  std::vector<std::string> cells;
};

// The rows of the table whose header row is kHeader, under the heading
// "Parameters" (before the next heading of the same or a higher level).
// Fails the test (and returns nothing) when the section or table is missing.
std::vector<Row> ReadParameterTable() {
  std::ifstream f(kReadme);
  EXPECT_TRUE(f.good()) << "cannot read " << kReadme;
  std::vector<std::string> lines;
  for (std::string l; std::getline(f, l);) lines.push_back(l);

  size_t i = 0;
  int level = 0;
  for (; i < lines.size(); ++i) {
    std::string text;
    const int lv = HeadingLevel(lines[i], &text);
    if (lv > 0 && text == "Parameters") {
      level = lv;
      break;
    }
  }
  if (level == 0) {
    ADD_FAILURE() << kReadme << ": no heading \"Parameters\"";
    return {};
  }
  for (++i; i < lines.size(); ++i) {
    std::string text;
    const int lv = HeadingLevel(lines[i], &text);
    if (lv > 0 && lv <= level) break;  // the section ended
    if (Cells(lines[i]) == kHeader) break;
  }
  if (i >= lines.size() || Cells(lines[i]) != kHeader) {
    ADD_FAILURE() << kReadme << ": no table with the header | parameter | unit | min | max | runtime | meaning | "
                  << "under \"Parameters\"";
    return {};
  }
  ++i;
  if (i >= lines.size() || Trim(lines[i]).rfind("|-", 0) != 0) {
    ADD_FAILURE() << kReadme << ":" << i + 1 << ": expected the table's separator row |---|...";
    return {};
  }
  std::vector<Row> rows;
  for (++i; i < lines.size() && !Trim(lines[i]).empty() && Trim(lines[i]).front() == '|'; ++i)
    rows.push_back({static_cast<int>(i + 1), Cells(lines[i])});
  return rows;
}

// The cell as a double; false when it is not exactly one number.
bool ParseNumber(const std::string& cell, double* v) {
  if (cell.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(cell.c_str(), &end);
  return end == cell.c_str() + cell.size();
}

TEST(ReadmeParameterTable, MatchesTheCodesTable) {
  size_t n = 0;
  const ParameterSpec* specs = ParameterSpecs(&n);
  std::map<std::string, const ParameterSpec*> code;
  for (size_t k = 0; k < n; ++k) code[specs[k].name] = &specs[k];

  const std::vector<Row> rows = ReadParameterTable();
  ASSERT_FALSE(rows.empty()) << kReadme << ": the parameter table has no rows";

  std::set<std::string> seen;
  for (const Row& row : rows) {
    const std::string where = std::string("README.md:") + std::to_string(row.line) + ": ";
    if (row.cells.size() != kHeader.size()) {
      ADD_FAILURE() << where << "expected " << kHeader.size() << " cells, got " << row.cells.size();
      continue;
    }
    const std::string name = StripBackticks(row.cells[0]);
    EXPECT_TRUE(seen.insert(name).second) << where << "parameter '" << name << "' is listed twice";
    const auto it = code.find(name);
    if (it == code.end()) {
      ADD_FAILURE() << where << "parameter '" << name << "' is not in kParameters (common/validate/validate.cc)";
      continue;
    }
    const ParameterSpec& spec = *it->second;

    const std::string want_unit = *spec.unit ? spec.unit : kNoUnit;
    EXPECT_EQ(StripBackticks(row.cells[1]), want_unit) << where << "parameter '" << name << "', column unit";

    double min = 0, max = 0;
    if (!ParseNumber(row.cells[2], &min)) {
      ADD_FAILURE() << where << "parameter '" << name << "', column min: '" << row.cells[2] << "' is not a number";
    } else {
      EXPECT_EQ(min, spec.min) << where << "parameter '" << name << "', column min";
    }
    if (!ParseNumber(row.cells[3], &max)) {
      ADD_FAILURE() << where << "parameter '" << name << "', column max: '" << row.cells[3] << "' is not a number";
    } else {
      EXPECT_EQ(max, spec.max) << where << "parameter '" << name << "', column max";
    }

    const std::string runtime = StripBackticks(row.cells[4]);
    const std::string want_runtime = spec.runtime ? "yes" : std::string("no (set by ") + spec.set_in + ")";
    EXPECT_EQ(runtime, want_runtime) << where << "parameter '" << name << "', column runtime";

    EXPECT_EQ(row.cells[5], spec.what) << where << "parameter '" << name << "', column meaning";
  }
  for (const auto& [name, spec] : code)
    EXPECT_TRUE(seen.count(name)) << kReadme << ": parameter '" << name << "' of kParameters has no row in the table";
}

// As validate_test.cc: a rejection whose message contains every fragment.
void ExpectRejected(const ValidationError& e, std::initializer_list<const char*> fragments) {
  ASSERT_TRUE(e.has_value()) << "expected a rejection";
  for (const char* f : fragments) EXPECT_NE(e->find(f), std::string::npos) << "'" << f << "' not in: " << *e;
}

kwsim_Command SetParameter(const char* name, double value) {
  kwsim_Command c{};
  std::snprintf(c.client_id, sizeof c.client_id, "gui-1");
  c.command_id = 1;
  c.kind = kwsim_COMMAND_SET_PARAMETER;
  std::snprintf(c.text, sizeof c.text, "%s", name);
  c.value = value;
  return c;
}

TEST(ValidateCommand, RejectsNonRuntimeParametersNamingWhereTheyAreSet) {
  ExpectRejected(ValidateCommand(SetParameter("toolstate_rate_hz", 250.0)),
                 {"Command.text", "toolstate_rate_hz", "cannot change while the server runs", "kwsim-server --toolstate-rate"});
  // Every non-runtime parameter, even with a value inside its range.
  size_t n = 0;
  const ParameterSpec* specs = ParameterSpecs(&n);
  size_t non_runtime = 0;
  for (size_t k = 0; k < n; ++k) {
    const ParameterSpec& s = specs[k];
    const auto e = ValidateCommand(SetParameter(s.name, 0.5 * (s.min + s.max)));
    if (s.runtime) {
      EXPECT_FALSE(e.has_value()) << s.name << ": " << *e;
    } else {
      ++non_runtime;
      ExpectRejected(e, {s.name, s.set_in});
    }
  }
  EXPECT_GT(non_runtime, 0u);
}

TEST(ValidateCommand, OutOfRangeValuesPrintTheirUnitOnlyWhenTheyHaveOne) {
  const auto dimensionless = ValidateCommand(SetParameter("thrust_scale", 7.0));
  ExpectRejected(dimensionless, {"Command.value (thrust_scale)", "7 is outside [0.5, 5]"});
  EXPECT_EQ(dimensionless->find("7 ]"), std::string::npos) << *dimensionless;
  EXPECT_EQ(dimensionless->find("5 ]"), std::string::npos) << *dimensionless;
  ExpectRejected(ValidateCommand(SetParameter("max_force_N", 40.0)),
                 {"Command.value (max_force_N)", "40 N is outside [0.5, 35 N]"});
}

}  // namespace
}  // namespace kwsim
