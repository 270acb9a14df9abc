# learn: networks, the policy and its model file, observations and rewards, the PPO and ES
# trainers, the learned controllers and the shipped models (embedded, src/CMakeLists.txt).
target_sources(debunch_core PRIVATE nn.cpp policy.cpp observation.cpp ppo.cpp trainer.cpp es.cpp
               policy_controller.cpp learned_controllers.cpp)
