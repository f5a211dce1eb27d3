#include <gtest/gtest.h>

#include "core/base/status.hpp"

namespace sscreg {
namespace {

Result<int> parse_positive(int v) {
  if (v <= 0) return invalid_argument("value {} must be positive", v);
  return v;
}

Result<int> doubled(int v) {
  SSCREG_ASSIGN_OR_RETURN(int x, parse_positive(v));
  return 2 * x;
}

Status check_both(int a, int b) {
  SSCREG_TRY(parse_positive(a).status());
  SSCREG_TRY(parse_positive(b).status());
  return {};
}

TEST(Status, CarriesCodeAndMessage) {
  const Status s = invalid_argument("file {}: offset {}", "a.las", 96);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_EQ(s.message(), "file a.las: offset 96");
  EXPECT_EQ(s.to_string(), "invalid_argument: file a.las: offset 96");
  EXPECT_EQ(s.with_context("reading").message(), "reading: file a.las: offset 96");
  EXPECT_TRUE(Status().ok());
  EXPECT_TRUE(Status().with_context("x").ok());
}

TEST(Result, PropagatesValuesAndFailures) {
  EXPECT_EQ(*doubled(4), 8);
  const auto bad = doubled(-1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), Code::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("-1"), std::string::npos);
  EXPECT_TRUE(check_both(1, 2).ok());
  EXPECT_EQ(check_both(1, 0).message(), "value 0 must be positive");
}

TEST(Status, CodesFollowGrpcNumbering) {
  // The server maps codes 1:1 onto gRPC's: the numbers are part of the contract.
  EXPECT_EQ(static_cast<int>(Code::kNotFound), 5);
  EXPECT_EQ(static_cast<int>(Code::kResourceExhausted), 8);
  EXPECT_EQ(static_cast<int>(Code::kUnauthenticated), 16);
  EXPECT_STREQ(code_name(Code::kDataLoss), "data_loss");
}

}  // namespace
}  // namespace sscreg
