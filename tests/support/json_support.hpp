#pragma once
// JSON files the commands write (reports, stats), for the CLI tests that check them.

#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace geomr::test {

/// The JSON of the file `path`; a missing file is a test failure (and a parse error after it).
inline nlohmann::json readJson(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  return nlohmann::json::parse(in);
}

}  // namespace geomr::test
