// The programs that link tcmalloc (armpc_link_allocator: armpc-service, the load driver, this
// test) get its memory in transparent huge pages where the kernel allows them
// (service/allocator/huge_pages.cpp): small allocations, the kind a service of thousands of loops
// makes, end up in 2 MB pages. tcmalloc's own system allocator grows its heap in small steps, so
// almost none of them would (0 of 550 MB at 10,000 loops with THP "madvise").
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::string thp_mode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  std::getline(in, line);
  return line;
}

long anon_huge_pages_kb() {
  std::ifstream in("/proc/self/smaps_rollup");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("AnonHugePages:", 0) == 0) {
      std::istringstream fields(line.substr(14));
      long kb = 0;
      fields >> kb;
      return kb;
    }
  return -1;
}

}  // namespace

TEST(HugePages, SmallAllocationsLieInHugePages) {
  if (dlsym(RTLD_DEFAULT, "tc_malloc") == nullptr) GTEST_SKIP() << "not linked with tcmalloc (a sanitizer build)";
  const std::string mode = thp_mode();
  if (mode.empty() || mode.find("[never]") != std::string::npos)
    GTEST_SKIP() << "transparent huge pages are off here: '" << mode << "'";
  const long before = anon_huge_pages_kb();
  ASSERT_GE(before, 0) << "no AnonHugePages in /proc/self/smaps_rollup";
  constexpr std::size_t block = 1000, total = std::size_t{64} << 20;
  std::vector<std::unique_ptr<char[]>> blocks;
  for (std::size_t n = 0; n < total; n += block) {
    blocks.emplace_back(new char[block]);
    std::memset(blocks.back().get(), 1, block);  // touched, as a loop's setup touches its data
  }
  const long gained_kb = anon_huge_pages_kb() - before;
  EXPECT_GE(gained_kb, static_cast<long>(total / 1024 / 2))
      << "of " << total / 1024 << " kB allocated, " << gained_kb << " kB in huge pages (THP: " << mode << ")";
}
