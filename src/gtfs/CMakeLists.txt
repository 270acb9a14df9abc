# gtfs: the CSV reader, the feed, the importer of a route and AVL delays.
target_sources(debunch_core PRIVATE csv.cpp feed.cpp import.cpp avl.cpp)
