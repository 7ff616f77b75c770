//! Statistical models of shape and colour, and the files they live in.
