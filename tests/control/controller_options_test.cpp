// ControllerOptions: the controller flags' defaults, --model values and the horizon's range.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "debunch/common/error.hpp"
#include "debunch/control/controllers.hpp"

namespace debunch {
namespace {

using ::testing::HasSubstr;

TEST(ControllerOptions, DefaultsAreTheFlagsDefaults) {
  const ControllerOptions o;
  EXPECT_EQ(o.headway_gain, 0.5);
  EXPECT_EQ(o.backward_gain, 0.5);
  EXPECT_EQ(o.two_way_gain, 1.0);
  EXPECT_EQ(o.mpc_horizon, 5);
  EXPECT_TRUE(o.models.empty());
  EXPECT_NO_THROW(o.validate());
}

TEST(ControllerOptions, ModelValuesAreFileOrNameEqualsFile) {
  ControllerOptions o;
  o.add_model("a.json");
  o.add_model("holding-only=b.json");
  o.add_model("c.json");  // a later one replaces an earlier one of the same name
  EXPECT_EQ(o.models.size(), 2u);
  EXPECT_EQ(o.models.at(""), "c.json");
  EXPECT_EQ(o.models.at("holding-only"), "b.json");
  EXPECT_EQ(o.model_args, (std::vector<std::string>{"a.json", "holding-only=b.json", "c.json"}));
}

TEST(ControllerOptions, TheHorizonRangeNamesFieldAndFlag) {
  EXPECT_EQ(ControllerOptions::horizon_problem(ControllerOptions::kMinHorizon), "");
  EXPECT_EQ(ControllerOptions::horizon_problem(ControllerOptions::kMaxHorizon), "");
  EXPECT_THAT(ControllerOptions::horizon_problem(0), HasSubstr("mpc_horizon"));
  ControllerOptions o;
  o.mpc_horizon = ControllerOptions::kMaxHorizon + 1;
  try {
    o.validate();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--horizon"));
    EXPECT_THAT(e.what(), HasSubstr("mpc_horizon"));
  }
  EXPECT_THROW(make_controller("mpc", o), Error);
  EXPECT_NO_THROW(make_controller("headway", o));  // only mpc reads the horizon
}

}  // namespace
}  // namespace debunch
