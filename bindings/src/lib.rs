//! The Python module `piste._native`.
