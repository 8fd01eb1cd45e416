// Validates .glb files with the Khronos glTF validator (npm gltf-validator); used by the
// tests. Prints one JSON line per file: errors, warnings and the validator's first messages.
// Exit status 1 when any file has errors.
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';

let failed = false;
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)));
  const issues = report.issues;
  const messages = issues.messages.slice(0, 10).map((m) => `${m.code} ${m.pointer ?? ''}: ${m.message}`);
  console.log(JSON.stringify({ file, errors: issues.numErrors, warnings: issues.numWarnings, messages }));
  if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
