// The controllers selectable by name on the command line (model.md §3).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "debunch/eval/evaluation.hpp"

namespace debunch {

// The settings of the named controllers, with the defaults, ranges and checks of their
// command-line flags (apps/options.hpp binds each field to its flag once, for every command
// that runs controllers; the help shows the defaults below).
struct ControllerOptions {
  double headway_gain = 0.5;   // --gain: g of `headway` (Daganzo 2009); any real number
  double backward_gain = 0.5;  // --backward-gain: g of `backward` (Bartholdi & Eisenstein 2012); any real number
  double two_way_gain = 1.0;   // --two-way-gain: g of `two-way` (Daganzo & Pilachowski 2011); any real number
  int mpc_horizon = 5;         // --horizon: n stops of `mpc`, in [kMinHorizon, kMaxHorizon]
  // --model: model files of learned controllers, by controller name, "" for any learned one.
  std::map<std::string, std::string> models;
  // The --model values as given, in order (FILE or NAME=FILE): what `models` was made of,
  // for commands that pass them on.
  std::vector<std::string> model_args;

  static constexpr int kMinHorizon = 1, kMaxHorizon = 100;

  // Adds one --model value: FILE (any learned controller) or NAME=FILE; a later value for
  // the same name replaces an earlier one.
  void add_model(const std::string& value);
  // What is wrong with mpc_horizon = n, naming the field and its flag; "" if nothing.
  static std::string horizon_problem(int n);
  // Throws debunch::Error naming the field and its flag when a field is out of its range.
  void validate() const;
};

// Every name, in the order of model.md §3. make_controller also takes "drl-robust", the model
// shipped in the binary; it is not listed here, so the paper's experiments that
// run every controller stay as they were.
std::vector<std::string> controller_names();
bool is_learned(const std::string& name);

// A factory for `name`; throws debunch::Error listing the valid names for an unknown
// one, or naming the missing --model of a learned controller. Model files are read and
// checked once here, so a bad file fails before anything runs.
NamedController make_controller(const std::string& name, const ControllerOptions& options);

// Refuses model files that no controller in `names` would read (debunch::Error): a
// model for any learned controller ("" key) when none is learned, or NAME=FILE when NAME
// is not a learned controller among `names`. A model file given to `headway` is a
// mistake, not something to ignore.
void check_model_files(const std::vector<std::string>& names, const ControllerOptions& options);

// The learned ones (drl and the single-strategy models), loading their model file.
NamedController make_learned_controller(const std::string& name, const ControllerOptions& options);

}  // namespace debunch
