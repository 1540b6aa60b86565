//! The bus node (written next).
