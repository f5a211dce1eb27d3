#pragma once
/// \file Text from files made fit for JSON, protobuf strings and terminals: LAS headers, VLR
/// descriptions, CRS strings and PLY comments are bytes that need not be UTF-8.

#include <string>
#include <string_view>

namespace sscreg {

/// `s` with every byte that does not belong to a well-formed UTF-8 sequence (stray
/// continuation bytes, truncated or overlong sequences, surrogates, code points past U+10FFFF)
/// replaced by U+FFFD; valid text is returned unchanged.
std::string valid_utf8(std::string_view s);

}  // namespace sscreg
