// The fixture of test_check_function_length.py (not compiled): one function of 90 body lines
// without a reason, whose body holds what a brace counter must not count: braces in string and
// character literals, in comments, in a raw string over several lines and in a preprocessor line.
#include <string>

#define FIXTURE_OPEN {
namespace fixture {

struct Counter {
  explicit Counter(int start) : value_{start}, name_("{") {}
  int value_;
  std::string name_;
};

int short_function(int x) { return x + 1; }

void long_without_reason(std::string& out) {
  out += "{";
  out += '{';
  out += "\"{";
  // {
  /* { */
  out += R"(
{
}}
)";
#define FIXTURE_CLOSE }
  int n = 1'000;
  out += std::to_string(n + 1);
  out += std::to_string(n + 2);
  out += std::to_string(n + 3);
  out += std::to_string(n + 4);
  out += std::to_string(n + 5);
  out += std::to_string(n + 6);
  out += std::to_string(n + 7);
  out += std::to_string(n + 8);
  out += std::to_string(n + 9);
  out += std::to_string(n + 10);
  out += std::to_string(n + 11);
  out += std::to_string(n + 12);
  out += std::to_string(n + 13);
  out += std::to_string(n + 14);
  out += std::to_string(n + 15);
  out += std::to_string(n + 16);
  out += std::to_string(n + 17);
  out += std::to_string(n + 18);
  out += std::to_string(n + 19);
  out += std::to_string(n + 20);
  out += std::to_string(n + 21);
  out += std::to_string(n + 22);
  out += std::to_string(n + 23);
  out += std::to_string(n + 24);
  out += std::to_string(n + 25);
  out += std::to_string(n + 26);
  out += std::to_string(n + 27);
  out += std::to_string(n + 28);
  out += std::to_string(n + 29);
  out += std::to_string(n + 30);
  out += std::to_string(n + 31);
  out += std::to_string(n + 32);
  out += std::to_string(n + 33);
  out += std::to_string(n + 34);
  out += std::to_string(n + 35);
  out += std::to_string(n + 36);
  out += std::to_string(n + 37);
  out += std::to_string(n + 38);
  out += std::to_string(n + 39);
  out += std::to_string(n + 40);
  out += std::to_string(n + 41);
  out += std::to_string(n + 42);
  out += std::to_string(n + 43);
  out += std::to_string(n + 44);
  out += std::to_string(n + 45);
  out += std::to_string(n + 46);
  out += std::to_string(n + 47);
  out += std::to_string(n + 48);
  out += std::to_string(n + 49);
  out += std::to_string(n + 50);
  out += std::to_string(n + 51);
  out += std::to_string(n + 52);
  out += std::to_string(n + 53);
  out += std::to_string(n + 54);
  out += std::to_string(n + 55);
  out += std::to_string(n + 56);
  out += std::to_string(n + 57);
  out += std::to_string(n + 58);
  out += std::to_string(n + 59);
  out += std::to_string(n + 60);
  out += std::to_string(n + 61);
  out += std::to_string(n + 62);
  out += std::to_string(n + 63);
  out += std::to_string(n + 64);
  out += std::to_string(n + 65);
  out += std::to_string(n + 66);
  out += std::to_string(n + 67);
  out += std::to_string(n + 68);
  out += std::to_string(n + 69);
  out += std::to_string(n + 70);
  out += std::to_string(n + 71);
  out += std::to_string(n + 72);
  out += std::to_string(n + 73);
  out += std::to_string(n + 74);
  out += std::to_string(n + 75);
  out += std::to_string(n + 76);
  out += std::to_string(n + 77);
  out += std::to_string(n + 78);
  out += std::to_string(n + 79);
}

}  // namespace fixture
