//! F/T sensor component (being written).
