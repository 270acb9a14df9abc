# control: the Controller interface and run(), the classic controllers, mpc.
target_sources(debunch_core PRIVATE controller.cpp controllers.cpp baselines.cpp mpc.cpp)
