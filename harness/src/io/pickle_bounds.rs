//! Bounds on what a pickle may build, checked before repugnant-pickle builds it: a
//! few bytes of opcodes can copy a value again and again (DUP, memo references that
//! nest themselves) or nest one value a million deep (TUPLE1), and the copies and
//! recursive drops that follow would exhaust memory or the stack. The opcodes are first
//! run on each value's size and depth only ([`check_growth`]); references are then
//! resolved within the same bounds ([`resolve`]), where a value that contains itself
//! runs out of them.

use std::collections::HashMap;

use repugnant_pickle::eval::PickleMemo;
use repugnant_pickle::ops::PickleOp;
use repugnant_pickle::value::fix_value;
use repugnant_pickle::Value;

/// The most values a pickle may hold once its references are resolved (262,144, about
/// 60 MB as built; 2 million let a 2.8 KB fuzzed `.npy` take 480 MB):
/// datasets' metas and MANO's file hold a few hundred (arrays count as one).
pub const MAX_PICKLE_VALUES: usize = 1 << 18;

/// The deepest nesting read (200): real pickles nest a dozen deep.
pub const MAX_PICKLE_DEPTH: u32 = 200;

fn too_many() -> String {
    format!(
        "it holds more than {MAX_PICKLE_VALUES} values once its shared references are \
         copied (a self-referencing or repeated structure?), more than graspbench reads"
    )
}

fn too_deep() -> String {
    format!("it nests values more than {MAX_PICKLE_DEPTH} deep, more than graspbench reads")
}

/// A value's size and depth in the dry run; `memo` is the memo entry it is stored as,
/// so that items added to it later grow the entry too.
#[derive(Clone, Copy)]
struct Shape {
    size: usize,
    depth: u32,
    memo: Option<u32>,
}

const LEAF: Shape = Shape {
    size: 1,
    depth: 1,
    memo: None,
};

/// The shape a memo reference pushes: its entry's, still that entry (items added to a
/// reference are added to the entry); a leaf if there is none.
fn got(memo: &HashMap<u32, Shape>, id: Option<u32>) -> Shape {
    id.and_then(|id| memo.get(&id)).copied().unwrap_or(LEAF)
}

/// Runs `ops` on sizes and depths only, as repugnant-pickle's `evaluate` runs them on
/// values (a memo reference counted as the value it copies), and refuses them if a
/// value would outgrow [`MAX_PICKLE_VALUES`] or [`MAX_PICKLE_DEPTH`]. Opcodes that
/// `evaluate` would refuse (a stack underrun, no mark) end the run: `evaluate` says why.
pub(crate) fn check_growth(ops: &[PickleOp]) -> Result<(), String> {
    let mut stack: Vec<Option<Shape>> = vec![]; // None: a MARK
    let mut memo: HashMap<u32, Shape> = HashMap::new();
    let join = |parts: &[Shape]| -> Result<Shape, String> {
        let size = parts
            .iter()
            .try_fold(1usize, |n, p| n.checked_add(p.size))
            .filter(|&n| n <= MAX_PICKLE_VALUES)
            .ok_or_else(too_many)?;
        let depth = 1 + parts.iter().map(|p| p.depth).max().unwrap_or(0);
        if depth > MAX_PICKLE_DEPTH {
            return Err(too_deep());
        }
        Ok(Shape {
            size,
            depth,
            memo: None,
        })
    };
    // A MARK popped as a value is one, as repugnant-pickle takes it.
    macro_rules! pop {
        () => {
            match stack.pop() {
                Some(s) => s.unwrap_or(LEAF),
                None => return Ok(()),
            }
        };
    }
    macro_rules! pop_mark {
        () => {{
            let Some(at) = stack.iter().rposition(Option::is_none) else {
                return Ok(());
            };
            let items: Vec<Shape> = stack.drain(at..).flatten().collect();
            items
        }};
    }
    // PUT: the top is stored, and stays as the entry it is.
    macro_rules! put {
        ($id:expr) => {{
            let id = $id;
            let entry = Shape {
                memo: Some(id),
                ..pop!()
            };
            memo.insert(id, entry);
            Some(entry)
        }};
    }
    for op in ops {
        use PickleOp as P;
        let pushed: Option<Shape> = match op {
            P::STOP => break,
            P::MARK => {
                stack.push(None);
                continue;
            }
            P::POP => {
                pop!();
                continue;
            }
            P::POP_MARK => {
                pop_mark!();
                continue;
            }
            P::PROTO(_) => continue,
            P::DUP => match stack.last() {
                Some(top) => *top,
                None => return Ok(()),
            },
            P::GET(id) => Some(got(&memo, id.parse().ok())),
            P::BINGET(id) => Some(got(&memo, Some(u32::from(*id)))),
            P::LONG_BINGET(id) => Some(got(&memo, Some(*id))),
            P::MEMOIZE => {
                // A copy of the top goes into the memo; the top stays.
                let id = memo.len() as u32;
                match stack.last_mut() {
                    Some(Some(top)) => {
                        top.memo = Some(id);
                        memo.insert(id, *top);
                    }
                    Some(None) => {
                        memo.insert(id, LEAF);
                    }
                    None => return Ok(()),
                }
                continue;
            }
            P::PUT(id) => put!(id.parse().unwrap_or(u32::MAX)),
            P::BINPUT(id) => put!(u32::from(*id)),
            P::LONG_BINPUT(id) => put!(*id),
            P::BINPERSID | P::TUPLE1 => Some(join(&[pop!()])?),
            P::TUPLE2 | P::REDUCE | P::BUILD | P::NEWOBJ | P::STACK_GLOBAL => {
                let (b, a) = (pop!(), pop!());
                Some(join(&[a, b])?)
            }
            P::TUPLE3 | P::NEWOBJ_EX => {
                let (c, b, a) = (pop!(), pop!(), pop!());
                Some(join(&[a, b, c])?)
            }
            P::OBJ => {
                let items = pop_mark!();
                if items.is_empty() {
                    // repugnant-pickle 0.0.1 indexes past the stack on this.
                    return Err("an OBJ opcode with no class after its mark".into());
                }
                Some(join(&items)?)
            }
            P::TUPLE | P::LIST | P::DICT | P::FROZENSET | P::INST(..) => Some(join(&pop_mark!())?),
            P::APPEND | P::SETITEM | P::APPENDS | P::SETITEMS | P::ADDITEMS => {
                let items: Vec<Shape> = match op {
                    P::APPEND => vec![pop!()],
                    P::SETITEM => vec![pop!(), pop!()],
                    _ => pop_mark!(),
                };
                let target = pop!();
                let mut parts = items;
                parts.push(Shape {
                    size: target.size - 1,
                    depth: target.depth - 1,
                    memo: None,
                });
                let grown = Shape {
                    memo: target.memo,
                    ..join(&parts)?
                };
                if let Some(id) = target.memo {
                    memo.insert(id, grown);
                }
                Some(grown)
            }
            _ => Some(LEAF),
        };
        stack.push(pushed);
    }
    Ok(())
}

/// `v` with its memo references replaced by copies of what they refer to, as
/// repugnant-pickle's `resolve_all_refs` does, but refused once it would hold more than
/// `budget` values or nest deeper than [`MAX_PICKLE_DEPTH`] (a value that contains
/// itself does both).
pub(crate) fn resolve<'a>(
    v: &Value<'a>,
    memo: &PickleMemo<'a>,
    depth: u32,
    budget: &mut usize,
) -> Result<Value<'a>, String> {
    if depth > MAX_PICKLE_DEPTH {
        return Err(too_deep());
    }
    *budget = budget.checked_sub(1).ok_or_else(too_many)?;
    let one = |x: &Value<'a>, budget: &mut usize| resolve(x, memo, depth + 1, budget).map(Box::new);
    let all = |xs: &[Value<'a>], budget: &mut usize| {
        xs.iter()
            .map(|x| resolve(x, memo, depth + 1, budget))
            .collect::<Result<Vec<_>, _>>()
    };
    let out = match v {
        Value::Ref(id) => {
            let target = memo
                .0
                .get(id)
                .ok_or("a reference to a value it never stored")?;
            return resolve(target, memo, depth + 1, budget);
        }
        Value::App(a, xs) => Value::App(one(a, budget)?, all(xs, budget)?),
        Value::Object(a, xs) => Value::Object(one(a, budget)?, all(xs, budget)?),
        Value::Build(a, b) => Value::Build(one(a, budget)?, one(b, budget)?),
        Value::Global(a, xs) => Value::Global(one(a, budget)?, all(xs, budget)?),
        Value::Seq(kind, xs) => Value::Seq(kind.clone(), all(xs, budget)?),
        Value::PersId(a) => Value::PersId(one(a, budget)?),
        other => other.clone(),
    };
    fix_value(out).map_err(|e| e.to_string())
}
