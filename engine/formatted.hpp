// printf-formatted text onto a stream, for the export formats: printf gives
// exact control of the digits (%.17g writes a double that reads back to the
// same bits), which iostream formatting makes verbose.
#pragma once
#include <cstdio>
#include <ostream>
#include <string>

namespace slipfork {

template <typename... Args>
void write_formatted(std::ostream& out, const char* format, Args... args) {
  const int n = std::snprintf(nullptr, 0, format, args...);
  if (n <= 0) return;
  std::string text(static_cast<std::size_t>(n) + 1, '\0');
  std::snprintf(text.data(), text.size(), format, args...);
  out.write(text.data(), n);
}

}  // namespace slipfork
