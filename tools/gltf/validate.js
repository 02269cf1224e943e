#!/usr/bin/env node
// Runs the Khronos glTF validator on each file given; prints one JSON line per file
// ({"file", "errors", "warnings", "messages"}) and exits 1 if any file has an error.
// External resources (.bin, images) are read from the file's folder, as a loader would.
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function check(file) {
  const dir = path.dirname(file);
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 50,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(dir, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  const issues = report.issues;
  const messages = issues.messages
    .filter((m) => m.severity <= 1)
    .map((m) => `${m.severity === 0 ? 'error' : 'warning'} ${m.code} ${m.pointer || ''}: ${m.message}`);
  return { file, errors: issues.numErrors, warnings: issues.numWarnings, messages };
}

(async () => {
  let failed = false;
  for (const f of process.argv.slice(2)) {
    const r = await check(f);
    console.log(JSON.stringify(r));
    failed = failed || r.errors > 0;
  }
  process.exit(failed ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(2); });
