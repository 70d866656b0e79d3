//! `hammerlab bench mpc` (filled in below).
