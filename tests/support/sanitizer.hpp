// Whether this test binary runs under AddressSanitizer (the ARMPC_SANITIZE build, Debug).
// Long statistical tests use a smaller size there: the sanitized Debug build is ~30x slower and
// its purpose is finding memory errors, which the smaller size exercises just as well.
#pragma once

namespace armpc::test {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif

}  // namespace armpc::test
