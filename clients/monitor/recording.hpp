// What `armpc-monitor plot` takes from a recording (the CSV `record` writes): the rows of each
// loop and the PNG they go to. The loop ids in a recording came from the wire: a row whose id is
// not an identifier (config/identifier.hpp) is refused, never written anywhere or plotted.
#pragma once

#include <filesystem>
#include <istream>
#include <map>
#include <ostream>
#include <string>

namespace armpc::monitor {

/// Every row after the header by its loop id (the second column), each row with its '\n'. A
/// refused row is reported on `errors` as `csv:line: loop: row refused: ...` and counted.
std::map<std::string, std::string> rows_by_loop(std::istream& in, const std::string& csv, std::ostream& errors,
                                                long& refused);

/// dir/monitor-LOOP.png as an absolute path, for an identifier `loop`: it stays in dir and
/// cannot start with gnuplot's '<' or '|' pipe prefixes.
std::filesystem::path plot_file(const std::filesystem::path& dir, const std::string& loop);

}  // namespace armpc::monitor
