// Text from files as UTF-8 (core/base/utf8.hpp), and Status messages made of it.
#include <gtest/gtest.h>

#include "core/base/status.hpp"
#include "core/base/utf8.hpp"

namespace sscreg {
namespace {

const std::string kReplacement = "\xEF\xBF\xBD";

TEST(Utf8, ValidTextIsKeptAndEveryIllFormedByteIsReplaced) {
  for (const std::string& ok : {std::string(), std::string("LASF_Projection"), std::string("Gau\xC3\x9F-Kr\xC3\xBCger \xE2\x80\x94 \xF0\x9F\x97\xBA")})
    EXPECT_EQ(valid_utf8(ok), ok);
  EXPECT_EQ(valid_utf8("ab\x82" "cd"), "ab" + kReplacement + "cd");           // a stray continuation byte
  EXPECT_EQ(valid_utf8("\xC3"), kReplacement);                                 // a sequence cut short at the end
  EXPECT_EQ(valid_utf8("\xE2\x80x"), kReplacement + kReplacement + "x");       // cut short within: each byte replaced
  EXPECT_EQ(valid_utf8("\xC0\xAF"), kReplacement + kReplacement);              // overlong '/'
  EXPECT_EQ(valid_utf8("\xE0\x80\xAF"), kReplacement + kReplacement + kReplacement);  // overlong, three bytes
  EXPECT_EQ(valid_utf8("\xED\xA0\x80"), kReplacement + kReplacement + kReplacement);  // a UTF-16 surrogate
  EXPECT_EQ(valid_utf8("\xF4\x90\x80\x80"), kReplacement + kReplacement + kReplacement + kReplacement);  // past U+10FFFF
  EXPECT_EQ(valid_utf8("\xF4\x8F\xBF\xBF"), "\xF4\x8F\xBF\xBF");               // U+10FFFF, the last code point
  EXPECT_EQ(valid_utf8(std::string("a\0b", 3)), std::string("a\0b", 3));       // NUL is text
}

TEST(Utf8, AStatusQuotingBytesOfAFileCarriesValidText) {
  const std::string user_id = "LASF_\xFF\xFEProj";
  const Status s = invalid_argument("VLR 0 ('{}') runs past the end of the file", user_id);
  EXPECT_EQ(s.message(), "VLR 0 ('LASF_" + kReplacement + kReplacement + "Proj') runs past the end of the file");
  EXPECT_EQ(valid_utf8(s.message()), s.message());
}

}  // namespace
}  // namespace sscreg
