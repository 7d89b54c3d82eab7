// Run the Khronos glTF-Validator on one file and print its JSON report on stdout.
// usage: node gltf_validate.js VALIDATOR_PACKAGE_DIR FILE
// Exit 0 when the report was produced (whatever it says), 3 when the file cannot be read,
// 4 when the validator itself fails.
"use strict";
const fs = require("fs");
const path = require("path");

const [packageDir, file] = process.argv.slice(2);
const validator = require(path.resolve(packageDir));

let bytes;
try {
    bytes = fs.readFileSync(file);
} catch (e) {
    process.stderr.write(`cannot read ${file}: ${e.message}\n`);
    process.exit(3);
}

const folder = path.dirname(path.resolve(file));
function externalResourceFunction(uri) {
    return new Promise((resolve, reject) => {
        fs.readFile(path.join(folder, decodeURIComponent(uri)), (err, data) => {
            if (err) reject(err.toString());
            else resolve(new Uint8Array(data));
        });
    });
}

validator
    .validateBytes(new Uint8Array(bytes), {
        uri: path.basename(file),
        maxIssues: 1000,
        writeTimestamp: false,
        externalResourceFunction,
    })
    .then((report) => {
        process.stdout.write(JSON.stringify(report));
    })
    .catch((error) => {
        process.stderr.write(`glTF-Validator failed: ${error}\n`);
        process.exit(4);
    });
