// The documented limits of a configuration (docs/configuration.md, "Limits"). A
// loader checks each number against them before it allocates anything sized by it, so a typo
// (mu: 100000, control_horizon: 20000, model_file: /dev/zero) ends in an error naming the file,
// line and key instead of minutes of work or std::bad_alloc. They are far above the thesis
// examples (mu 10..26, N2 30) and keep --check-config, which designs and certifies every loop,
// within seconds.
#pragma once

#include <cstddef>

namespace armpc::config {

inline constexpr int max_signals = 16;         ///< outputs ny and inputs nu of a model
inline constexpr int max_markov_blocks = 200;  ///< mu
inline constexpr int max_residual_order = 20;  ///< n (ARX residual, also n: auto's search)
inline constexpr int max_model_memory = 400;   ///< ny * (mu + n): the output history the model and its observer carry
inline constexpr int max_delay_samples = 500;  ///< delay of a transfer-function channel
inline constexpr int max_prediction_horizon = 500;  ///< N2 (also Nd)
inline constexpr int max_control_horizon = 50;      ///< M
inline constexpr int max_predicted_outputs = 2000;  ///< ny * N2: rows of the dynamic matrix
inline constexpr int max_moves = 200;               ///< nu * M: columns of the dynamic matrix
/// Every duration in seconds (sample_time, max_sample_age, time_budget, ...) lies in
/// [min_duration_s, max_duration_s]: the runtime holds them as int64 nanoseconds (which carry
/// 9.2e9 s) and a microsecond is below any sample interval DDS can serve.
inline constexpr double min_duration_s = 1e-6;
inline constexpr double max_duration_s = 1e6;
/// `trend.decimation`: a Trend every N answered intervals (0: none). Above this a loop's trend
/// would be too sparse to plot; it also keeps the countdown far from overflow.
inline constexpr int max_trend_decimation = 100000;
/// `performance.window`: intervals in the assessment's sliding window (its buffers are sized by it).
inline constexpr int max_performance_window = 100000;
/// A configuration, model or simulation file is read only when it is a regular file of at most
/// this many bytes.
inline constexpr std::size_t max_file_bytes = std::size_t{16} << 20;

}  // namespace armpc::config
