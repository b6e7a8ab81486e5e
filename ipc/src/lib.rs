//! piste's shared-memory transport. The engine-as-a-server and its iceoryx2 payloads are not built yet;
//! learners reach the engine in-process through the Python package for now.
