//! The one fact graspbench needs from a URDF: its first mesh's file name and scale
//! (collision geometry preferred over visual).

/// The `<mesh filename=... scale=...>` of a URDF's first mesh (collision geometry
/// preferred over visual).
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfMesh {
    /// The `filename` attribute as written (relative, or `package://...`).
    pub filename: String,
    /// `[1, 1, 1]` when the URDF gives none.
    pub scale: [f64; 3],
}

impl UrdfMesh {
    /// The scale when it is the same on all three axes.
    pub fn uniform_scale(&self) -> Option<f64> {
        let [x, y, z] = self.scale;
        let tol = 1e-9 * x.abs().max(1.0);
        ((x - y).abs() <= tol && (x - z).abs() <= tol).then_some(x)
    }
}

/// Parses the mesh file name and scale of a URDF (enough XML for URDF's `<mesh/>`
/// elements: attributes in either quote, in any order, comments skipped). The scale is
/// one number or three; `package://` prefixes are kept as written.
pub fn parse_urdf_mesh(text: &str) -> std::result::Result<UrdfMesh, String> {
    let text = strip_xml_comments(text);
    let collision = text.find("<collision").map(|i| &text[i..]);
    let found = collision
        .and_then(first_mesh_tag)
        .or_else(|| first_mesh_tag(&text))
        .ok_or("no <mesh> element")?;
    let filename = xml_attr(found, "filename").ok_or("<mesh> without a filename")?;
    if filename.is_empty() {
        return Err("<mesh> with an empty filename".into());
    }
    let scale = match xml_attr(found, "scale") {
        None => [1.0; 3],
        Some(s) => {
            let v: Vec<f64> = s
                .split_whitespace()
                .map(|t| {
                    t.parse::<f64>()
                        .map_err(|_| format!("bad mesh scale `{s}`"))
                })
                .collect::<std::result::Result<_, _>>()?;
            let v = match v.as_slice() {
                [a] => [*a; 3],
                [a, b, c] => [*a, *b, *c],
                _ => return Err(format!("mesh scale `{s}` is not one or three numbers")),
            };
            if !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(format!("mesh scale `{s}` must be positive"));
            }
            v
        }
    };
    Ok(UrdfMesh {
        filename: xml_unescape(&filename),
        scale,
    })
}

pub(super) fn strip_xml_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find("<!--") {
        out.push_str(&rest[..i]);
        match rest[i..].find("-->") {
            Some(j) => rest = &rest[i + j + 3..],
            None => return out,
        }
    }
    out.push_str(rest);
    out
}

/// The attributes of the first `<mesh ...>` tag in `text`.
pub(super) fn first_mesh_tag(text: &str) -> Option<&str> {
    let mut from = 0;
    while let Some(i) = text[from..].find("<mesh") {
        let start = from + i + 5;
        let next = text[start..].chars().next()?;
        if next.is_whitespace() || next == '/' || next == '>' {
            let end = text[start..].find('>')?;
            return Some(&text[start..start + end]);
        }
        from = start;
    }
    None
}

pub(super) fn xml_attr(tag: &str, key: &str) -> Option<String> {
    let mut rest = tag;
    loop {
        let i = rest.find(key)?;
        let before_ok = i == 0 || rest[..i].ends_with(|c: char| c.is_whitespace());
        let after = rest[i + key.len()..].trim_start();
        if before_ok {
            if let Some(after) = after.strip_prefix('=') {
                let after = after.trim_start();
                let quote = after.chars().next()?;
                if quote == '"' || quote == '\'' {
                    let body = &after[1..];
                    let end = body.find(quote)?;
                    return Some(body[..end].to_string());
                }
            }
        }
        rest = &rest[i + key.len()..];
    }
}

pub(super) fn xml_unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}
