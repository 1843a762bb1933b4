//! Readers for the vibration files plant engineers bring, and the dataset manifest.
