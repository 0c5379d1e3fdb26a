//! G-HOP's text prompts: the official code's `Obj2Text` template, "an image of a hand
//! grasping a {category}", with the category's attributes from the paper appended when
//! asked (the code's own attribute path, `text += + ', ' + p`, raises in Python, so the
//! released model was trained without them: off by default). The empty prompt is the
//! unconditional one.

use std::collections::BTreeMap;
use std::sync::OnceLock;

/// The template of `utils/obj2text.py`.
pub const TEMPLATE_PREFIX: &str = "an image of a hand grasping";

/// G-HOP's 155 categories with their attributes (from the paper; `assets/ghop_categories.tsv`).
pub fn categories() -> &'static BTreeMap<String, Vec<String>> {
    static TABLE: OnceLock<BTreeMap<String, Vec<String>>> = OnceLock::new();
    TABLE.get_or_init(|| {
        include_str!("../assets/ghop_categories.tsv")
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let (cat, attrs) = l.split_once('\t').unwrap_or((l, ""));
                let attrs = attrs
                    .split(',')
                    .map(|a| a.trim().to_string())
                    .filter(|a| !a.is_empty())
                    .collect();
                (cat.trim().to_string(), attrs)
            })
            .collect()
    })
}

/// The prompt of a category: "" stays "" (unconditional), an already templated text is
/// kept as it is (as `Obj2Text`), otherwise the template, lower-cased, and with
/// `attributes` the category's attributes appended after commas. An unknown category
/// is an error only when attributes are asked for.
pub fn prompt(category: &str, attributes: bool) -> Result<String, String> {
    let c = category.trim();
    if c.is_empty() {
        return Ok(String::new());
    }
    if c.starts_with(TEMPLATE_PREFIX) {
        return Ok(c.to_string());
    }
    let c = c.to_lowercase();
    let mut text = format!("{TEMPLATE_PREFIX} a {c}");
    if attributes {
        let attrs = categories().get(&c).ok_or_else(|| {
            format!(
                "category `{c}` has no attributes in G-HOP's table of {} categories",
                categories().len()
            )
        })?;
        for a in attrs {
            text.push_str(", ");
            text.push_str(a);
        }
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prompts_follow_the_official_template() {
        assert_eq!(categories().len(), 155);
        assert_eq!(
            prompt("Mug", false).unwrap(),
            "an image of a hand grasping a mug"
        );
        assert_eq!(
            prompt("plate", true).unwrap(),
            "an image of a hand grasping a plate, medium, flat, circular"
        );
        assert_eq!(prompt("", true).unwrap(), "");
        let t = "an image of a hand grasping a kettle";
        assert_eq!(prompt(t, true).unwrap(), t);
        assert!(prompt("spaceship", true).unwrap_err().contains("spaceship"));
        assert_eq!(
            prompt("spaceship", false).unwrap(),
            "an image of a hand grasping a spaceship"
        );
    }
}
