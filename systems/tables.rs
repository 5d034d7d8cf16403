//! The two macros every stage's system reads its shard's tables with.

/// Binds `$name` to the one table of `$query` as a mutable slice (empty if no entity),
/// bypassing change detection. Every kind of entity lives in one table of its shard's
/// world (see [`crate::sim::components`]), rows in env order.
macro_rules! table_mut {
    ($query:expr, $name:ident) => {
        let mut __iter = $query
            .contiguous_iter_mut()
            .expect("component tables are dense");
        let mut __table = __iter.next();
        debug_assert!(__iter.next().is_none(), "one table per entity kind");
        let $name = match __table.as_mut() {
            Some(t) => t.bypass_change_detection(),
            None => &mut [],
        };
    };
}
pub(crate) use table_mut;

/// Binds `$name` to the one table of `$query` as a shared slice.
macro_rules! table_ref {
    ($query:expr, $name:ident) => {
        let mut __iter = $query
            .contiguous_iter()
            .expect("component tables are dense");
        let $name: &[_] = __iter.next().unwrap_or(&[]);
    };
}
pub(crate) use table_ref;
