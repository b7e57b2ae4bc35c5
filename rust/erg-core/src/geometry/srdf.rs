//! The `<disable_collisions>` entries of an SRDF.

use crate::error::{ErgError, Result};

/// The link pairs an SRDF disables (`<disable_collisions link1=".." link2=".."/>`).
///
/// # Arguments
/// * `text` - the SRDF document.
///
/// # Returns
/// One `(link1, link2)` per entry, in document order.
pub fn disabled_collision_pairs(text: &str) -> Result<Vec<(String, String)>> {
    let doc = roxmltree::Document::parse(text).map_err(|e| ErgError::Urdf(format!("SRDF: {e}")))?;
    doc.descendants()
        .filter(|n| n.has_tag_name("disable_collisions"))
        .map(|n| {
            let attr = |name: &str| {
                n.attribute(name).map(str::to_string).ok_or_else(|| {
                    ErgError::Urdf(format!("SRDF: <disable_collisions> without {name} (line {})", doc.text_pos_at(n.range().start).row))
                })
            };
            Ok((attr("link1")?, attr("link2")?))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_pairs_and_rejects_bad_entries() {
        let ok = r#"<robot name="r"><disable_collisions link1="a" link2="b" reason="Adjacent"/></robot>"#;
        assert_eq!(disabled_collision_pairs(ok).unwrap(), vec![("a".to_string(), "b".to_string())]);
        assert!(disabled_collision_pairs(r#"<robot><disable_collisions link1="a"/></robot>"#).is_err());
        assert!(disabled_collision_pairs("<robot>").is_err());
    }
}
