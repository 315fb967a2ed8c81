// The error channels of DESIGN.md: InputError for anything a user wrote (exit code 2),
// NumericalError for a solver that could not proceed (exit code 3), OutputError for a result
// that could not be written (exit code 4), and IBRSIM_CHECK for internal invariants (abort with
// a message). Loss of synchronism is a result, not an error.
#pragma once

#include <stdexcept>
#include <string>

namespace ibrsim {

inline constexpr int kExitOk = 0;
inline constexpr int kExitInputError = 2;
inline constexpr int kExitNumericalError = 3;
inline constexpr int kExitOutputError = 4;

// Where a user's value came from: "file.toml:12" or "--set a.b=c". Empty when unknown.
struct InputLocation {
  std::string file;
  int line = 0;               // 1-based; 0 = no line (e.g. command-line override, whole file)
  std::string override_text;  // the --set argument, when the value came from the command line

  std::string to_string() const;
};

class InputError : public std::runtime_error {
 public:
  // `key` is the dotted path of the offending key ("converter.gfl.pll.ki"), may be empty.
  InputError(InputLocation where, std::string key, std::string message);
  const InputLocation& where() const { return where_; }
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  InputLocation where_;
  std::string key_;
  std::string message_;
};

class NumericalError : public std::runtime_error {
 public:
  // What failed. kNoSolution: the model's own equations have no solution (an ideal converter
  // whose algebraic equations lose their root, eq. 11; no steady state): a property of the
  // model, which a study such as the CCT may count as a loss of synchronism. kDiverged: a state
  // left every physical bound or became non-finite. kSolver: the solver could not proceed.
  enum class Kind { kSolver, kNoSolution, kDiverged };
  // `time_s` < 0 when the failure is not in a time-domain run; `state` describes the failing
  // quantity and its value.
  NumericalError(double time_s, std::string state, std::string message, Kind kind = Kind::kSolver);
  double time_s() const { return time_s_; }
  const std::string& state() const { return state_; }
  Kind kind() const { return kind_; }

 private:
  double time_s_;
  std::string state_;
  Kind kind_;
};

// An output that could not be written (a full disk, a path that is not a folder, a closed
// stream): exit code 4, with the path and the reason. Nothing is reported as written that was not.
class OutputError : public std::runtime_error {
 public:
  OutputError(const std::string& path, const std::string& reason)
      : std::runtime_error(path + ": " + reason) {}
};

[[noreturn]] void check_failed(const char* expr, const char* file, int line,
                               const std::string& msg);

}  // namespace ibrsim

// Always-on invariant check (also in release builds).
#define IBRSIM_CHECK(expr, msg)                                            \
  do {                                                                     \
    if (!(expr)) ::ibrsim::check_failed(#expr, __FILE__, __LINE__, (msg)); \
  } while (0)
