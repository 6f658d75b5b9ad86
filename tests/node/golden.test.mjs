// The wire contract from another language: every golden payload in schemas/examples/ is decoded
// with @msgpack/msgpack and validated against its JSON Schema (schemas/json/, draft 2020-12)
// with ajv. Binary fields (msgpack bin, Uint8Array here) are strings in the schema: base64.
// Run through pytest (tests/integration/test_node_contract.py) or `npm ci && npm test` here.
import assert from "node:assert/strict";
import { readdirSync, readFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { test } from "node:test";
import { fileURLToPath } from "node:url";

import { decode } from "@msgpack/msgpack";
import Ajv2020 from "ajv/dist/2020.js";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const schemasDir = join(root, "schemas", "json");
const examplesDir = join(root, "schemas", "examples");

/** A decoded payload as JSON: Uint8Array (msgpack bin) becomes base64, like the .json files. */
function toJson(value) {
  if (value instanceof Uint8Array) return Buffer.from(value).toString("base64");
  if (Array.isArray(value)) return value.map(toJson);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, toJson(v)]));
  }
  return value;
}

const ajv = new Ajv2020({ strict: true, strictTypes: false, strictTuples: false, allErrors: true });
ajv.addKeyword("x-deixis-encoding");
ajv.addKeyword("x-deixis-schema-version");
ajv.addKeyword("x-deixis-layouts"); // People2D: keypoint names per layout
ajv.addFormat("binary", true); // bytes: any base64 string

const readJson = (path) => JSON.parse(readFileSync(path, "utf8"));
const stem = (file, ext) => file.slice(0, -ext.length);
const schemaNames = readdirSync(schemasDir).filter((f) => f.endsWith(".json")).map((f) => stem(f, ".json")).sort();
const payloadNames = readdirSync(examplesDir).filter((f) => f.endsWith(".msgpack")).map((f) => stem(f, ".msgpack")).sort();
// NAME.VARIANT.msgpack is a second example of message NAME (e.g. People2D.blazepose33).
const messageOf = (payload) => payload.split(".")[0];
const validators = new Map(schemaNames.map((n) => [n, ajv.compile(readJson(join(schemasDir, `${n}.json`)))]));

test("every message schema has a golden payload", () => {
  assert.ok(schemaNames.length >= 20, `only ${schemaNames.length} schemas`);
  assert.deepEqual([...new Set(payloadNames.map(messageOf))], schemaNames);
});

test("People2D has a golden payload in each keypoint layout", () => {
  const layouts = payloadNames
    .filter((n) => messageOf(n) === "People2D")
    .map((n) => decode(readFileSync(join(examplesDir, `${n}.msgpack`))).layout)
    .sort();
  assert.deepEqual(layouts, ["blazepose33", "coco17"]);
  const schema = readJson(join(schemasDir, "People2D.json"));
  assert.deepEqual([...schema.properties.layout.enum].sort(), ["blazepose33", "coco17"]);
  assert.deepEqual(Object.keys(schema["x-deixis-layouts"]).sort(), ["blazepose33", "coco17"]);
  assert.equal(schema["x-deixis-layouts"].coco17.length, 17);
  assert.equal(schema["x-deixis-layouts"].blazepose33.length, 33);
  for (const n of payloadNames.filter((n) => messageOf(n) === "People2D")) {
    const msg = decode(readFileSync(join(examplesDir, `${n}.msgpack`)));
    const names = new Set(schema["x-deixis-layouts"][msg.layout]);
    for (const person of msg.people) {
      for (const k of Object.keys(person.keypoints)) assert.ok(names.has(k), `${n}: ${k} not in ${msg.layout}`);
    }
  }
});

for (const name of payloadNames) {
  test(`${name}: decodes and validates against its schema`, () => {
    const message = messageOf(name);
    const schema = readJson(join(schemasDir, `${message}.json`));
    assert.match(schema["x-deixis-encoding"], new RegExp(`^application/msgpack;deixis\\.${message}/\\d+$`));
    const decoded = toJson(decode(readFileSync(join(examplesDir, `${name}.msgpack`))));
    const validate = validators.get(message);
    assert.ok(validate(decoded), `${name}: ${ajv.errorsText(validate.errors)}`);
    assert.deepStrictEqual(decoded, readJson(join(examplesDir, `${name}.json`)));
  });
}

test("the validator rejects a broken message", () => {
  const frame = toJson(decode(readFileSync(join(examplesDir, "Frame.msgpack"))));
  const validate = validators.get("Frame");
  const { seq, ...withoutSeq } = frame;
  assert.equal(validate(withoutSeq), false);
  assert.equal(validate({ ...frame, seq: "seven" }), false);
  assert.equal(validate({ ...frame, extra: 1 }), false);
});
