#include "recording.hpp"

#include "config/identifier.hpp"

namespace armpc::monitor {

std::map<std::string, std::string> rows_by_loop(std::istream& in, const std::string& csv, std::ostream& errors,
                                                long& refused) {
  std::map<std::string, std::string> rows;
  std::string line;
  std::getline(in, line);  // header
  for (long number = 2; std::getline(in, line); ++number) {
    const auto a = line.find(',');
    const auto b = a == std::string::npos ? a : line.find(',', a + 1);
    if (b == std::string::npos) continue;
    const std::string loop = line.substr(a + 1, b - a - 1);
    if (auto e = config::identifier_problem(loop, "loop id")) {
      errors << csv << ":" << number << ": loop: row refused: " << *e << "\n";
      ++refused;
      continue;
    }
    rows[loop] += line + '\n';
  }
  return rows;
}

std::filesystem::path plot_file(const std::filesystem::path& dir, const std::string& loop) {
  return std::filesystem::absolute(dir / ("monitor-" + loop + ".png")).lexically_normal();
}

}  // namespace armpc::monitor
